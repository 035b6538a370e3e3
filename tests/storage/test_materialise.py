"""Materialising episodes: one keyed commit per call, idempotent re-runs, tags, lineage, round-trips."""

from __future__ import annotations

import lance
import numpy as np
import pyarrow as pa
import pytest

from schemas import Episode, EpisodeMeta, InputError, Lineage
from storage import (
    DatasetRef,
    diff_versions,
    list_episode_ids,
    list_tags,
    list_versions,
    materialise,
    open_frames,
    read_episode,
    read_episodes,
    restore_version,
)
from storage.arrow_codec import frames_table
from storage.write import EPISODES_PROP, FRAME_KEYS, _as_legacy_extras, merge_commit, tag_conflict


def make_episode(eid: str, T: int = 5, N: int = 16, seed: int = 0, **lineage) -> Episode:
    rng = np.random.default_rng(seed)
    return Episode(
        meta=EpisodeMeta(episode_id=eid, task="toy", lineage=Lineage(**lineage)),
        point_cloud=rng.normal(size=(T, N, 6)).astype(np.float32),
        point_cloud_cam=rng.normal(size=(T, N, 6)).astype(np.float32),
        agent_pos=rng.normal(size=(T, 7)).astype(np.float32),
        action=rng.normal(size=(T, 10)).astype(np.float32),
        ee_pose=rng.normal(size=(T, 7)).astype(np.float32),
        gripper=rng.random(T).astype(np.float32),
        timestamp_s=np.arange(T) / 30.0,
        extras={"front_point_cloud": rng.normal(size=(T, N, 6)).astype(np.float32)},
    )


def test_an_episode_round_trips_through_the_dataset(tmp_path):
    ep = make_episode("a", placement_id=3, perturbation_id=1, generated=True, source_episode_id="src")
    materialise(str(tmp_path), [ep], tag="first")
    back = read_episode(str(tmp_path), "a")
    for name in (
        "point_cloud",
        "point_cloud_cam",
        "agent_pos",
        "action",
        "ee_pose",
        "gripper",
        "timestamp_s",
    ):
        np.testing.assert_array_equal(getattr(back, name), getattr(ep, name), err_msg=name)
    assert back.cam_pose is None
    np.testing.assert_array_equal(back.extras["front_point_cloud"], ep.extras["front_point_cloud"])
    assert back.meta == ep.meta


def test_rewriting_the_same_episodes_adds_no_rows_and_no_version(tmp_path):
    eps = [make_episode("a"), make_episode("b", seed=1)]
    first = materialise(str(tmp_path), eps)
    again = materialise(str(tmp_path), eps)
    assert again.episodes_written == 0 and again.episodes_unchanged == 2
    assert again.frames_version == first.frames_version
    assert list_versions(str(tmp_path))[-1].frame_rows == 10


def test_a_changed_episode_replaces_its_rows_by_key(tmp_path):
    materialise(str(tmp_path), [make_episode("a"), make_episode("b", seed=1)])
    result = materialise(str(tmp_path), [make_episode("a", seed=7)])
    assert result.episodes_written == 1 and result.frame_rows_written == 5
    assert list_versions(str(tmp_path))[-1].frame_rows == 10
    np.testing.assert_array_equal(read_episode(str(tmp_path), "a").action, make_episode("a", seed=7).action)


def test_each_version_can_be_read_back_by_number_or_tag(tmp_path):
    uri = str(tmp_path)
    v1 = materialise(uri, [make_episode("a")], tag="one").frames_version
    materialise(uri, [make_episode("b", seed=1)], tag="two")
    assert list_episode_ids(f"{uri}@{v1}") == ["a"]
    assert list_episode_ids(f"{uri}@one") == ["a"]
    assert list_episode_ids(f"{uri}@two") == ["a", "b"]
    assert list_tags(uri) == {"one": v1, "two": v1 + 1}


def test_lineage_is_stored_with_the_commit(tmp_path):
    materialise(str(tmp_path), [make_episode("a")], lineage={"spec_hash": "abc"}, flow_run_id="run-1")
    info = list_versions(str(tmp_path))[-1]
    assert info.lineage["spec_hash"] == "abc" and info.lineage["flow_run_id"] == "run-1"


def test_diff_names_added_removed_and_changed_episodes(tmp_path):
    uri = str(tmp_path)
    materialise(uri, [make_episode("a"), make_episode("b", seed=1)], tag="v1")
    materialise(uri, [make_episode("b", seed=2), make_episode("c", seed=3)], tag="v2")
    d = diff_versions(uri, "v1", "v2")
    assert d.added == ["c"] and d.removed == [] and list(d.changed) == ["b"]
    assert "content_hash" in d.changed["b"]


def test_restoring_an_old_version_makes_it_latest(tmp_path):
    uri = str(tmp_path)
    materialise(uri, [make_episode("a")], tag="v1")
    materialise(uri, [make_episode("b", seed=1)])
    restored = restore_version(uri, "v1")
    assert list_episode_ids(uri) == ["a"]
    assert [e.meta.episode_id for e in read_episodes(uri)] == ["a"]
    assert [e.meta.episode_id for e in read_episodes(f"{uri}@{restored}")] == ["a"]  # by its new number
    lineage = list_versions(uri)[-1].lineage
    assert lineage["flow"] == "restore" and lineage["restored_version"] == "1"


def test_a_tag_cannot_be_moved_to_another_version_and_nothing_is_written(tmp_path):
    uri = str(tmp_path)
    materialise(uri, [make_episode("a")], tag="t")
    materialise(uri, [make_episode("b", seed=1)], tag="newest")
    with pytest.raises(InputError, match="'t' already names version 1"):
        materialise(uri, [make_episode("c", seed=2)], tag="t")
    # naming the latest version does not let a commit that writes something move the tag either
    with pytest.raises(InputError, match="'newest' already names version 2"):
        materialise(uri, [make_episode("c", seed=2)], tag="newest")
    assert list_episode_ids(uri) == ["a", "b"] and len(list_versions(uri)) == 2
    assert materialise(uri, [make_episode("b", seed=1)], tag="newest").episodes_written == 0  # a re-run


def test_a_tag_conflicts_only_when_it_names_an_older_version(tmp_path):
    uri = str(tmp_path)
    assert tag_conflict(uri, "t") is None  # no dataset yet
    materialise(uri, [make_episode("a")], tag="t")
    assert tag_conflict(uri, "t") is None and tag_conflict(uri, "other") is None  # t names the latest
    materialise(uri, [make_episode("b", seed=1)])
    assert tag_conflict(uri, "t") == 1 and tag_conflict(uri, "other") is None


def test_an_episode_rewritten_shorter_keeps_only_its_new_frames(tmp_path):
    uri = str(tmp_path)
    materialise(uri, [make_episode("a", T=5), make_episode("z", T=4, seed=3)])
    shorter = make_episode("a", T=3, seed=1)
    r = materialise(uri, [shorter])
    assert r.frame_rows_written == 3 and len(list_versions(uri)) == 2  # still one commit
    frames = open_frames(uri).to_table(columns=["episode_id", "frame"]).to_pylist()
    assert sorted((f["episode_id"], f["frame"]) for f in frames) == [("a", 0), ("a", 1), ("a", 2)] + [
        ("z", k) for k in range(4)
    ]
    np.testing.assert_array_equal(read_episode(uri, "a").point_cloud, shorter.point_cloud)


def _of(owner: str):
    return lambda meta: meta.spec_name == owner


def _owned(eid: str, owner: str, seed: int = 0) -> Episode:
    ep = make_episode(eid, seed=seed)
    return Episode(**{**ep.__dict__, "meta": ep.meta.model_copy(update={"spec_name": owner})})


def test_a_write_that_replaces_its_own_episodes_deletes_those_it_no_longer_brings_in_one_commit(tmp_path):
    uri = str(tmp_path)
    materialise(uri, [_owned("a1", "a"), _owned("a2", "a"), _owned("b1", "b"), make_episode("rec")])
    r = materialise(uri, [_owned("a1", "a", seed=1)], replaces=_of("a"))
    assert list_episode_ids(uri) == ["a1", "b1", "rec"]
    assert sorted(set(open_frames(uri).to_table(columns=["episode_id"])["episode_id"].to_pylist())) == [
        "a1",
        "b1",
        "rec",
    ]
    assert (r.episodes_written, r.episodes_deleted, r.frames_version) == (1, 1, 2)
    assert [v.version for v in list_versions(uri)] == [1, 2]
    assert sorted(diff_versions(uri, 1, 2).removed) == ["a2"]


def test_a_write_that_only_deletes_replaced_episodes_is_one_version_and_its_rerun_none(tmp_path):
    uri = str(tmp_path)
    materialise(uri, [_owned("a1", "a"), _owned("a2", "a"), _owned("b1", "b")])
    r = materialise(uri, [_owned("a1", "a")], replaces=_of("a"))
    assert (r.episodes_written, r.episodes_unchanged, r.episodes_deleted) == (0, 1, 1)
    assert list_episode_ids(uri) == ["a1", "b1"] and open_frames(uri).count_rows() == 2 * 5
    again = materialise(uri, [_owned("a1", "a")], replaces=_of("a"))
    assert again.episodes_deleted == 0 and [v.version for v in list_versions(uri)] == [1, 2]


def test_a_default_tag_that_is_taken_gets_the_first_free_suffix(tmp_path):
    uri = str(tmp_path)
    assert materialise(uri, [make_episode("a")], default_tag="gen").tag == "gen"
    assert materialise(uri, [make_episode("a")], default_tag="gen").tag == "gen"  # a re-run keeps it
    materialise(uri, [make_episode("b", seed=1)], tag="gen.2")
    assert materialise(uri, [make_episode("c", seed=2)], default_tag="gen").tag == "gen.3"
    restore_version(uri, "gen")  # the commit after a restore: gen names an older version now
    assert materialise(uri, [make_episode("b", seed=1)], default_tag="gen").tag == "gen.4"
    assert materialise(uri, [make_episode("d", seed=3)], tag="mine", default_tag="gen").tag == "mine"


def test_episodes_of_another_layout_are_refused_before_anything_is_written(tmp_path):
    uri = str(tmp_path)
    with pytest.raises(
        InputError,
        match=r"point_cloud: episode 'b' holds 8 points per frame, episode 'a' 16 points per frame: "
        "one dataset holds one point count",
    ):
        materialise(uri, [make_episode("a", N=16), make_episode("b", N=8)])
    assert not (tmp_path / "frames.lance").exists()
    materialise(uri, [make_episode("a", N=16)])
    with pytest.raises(
        InputError, match=r"point_cloud: episode 'b' holds 8 points per frame, the dataset 16 points"
    ):
        materialise(uri, [make_episode("b", N=8)])
    plain = make_episode("c", seed=2)
    plain.extras["labels"] = np.zeros((5, 16, 6), np.float32)
    with pytest.raises(InputError, match="labels: episode 'c' holds a column the dataset lacks"):
        materialise(uri, [plain])
    assert list_episode_ids(uri) == ["a"] and len(list_versions(uri)) == 1


def test_a_writer_killed_between_its_two_commits_is_repaired_by_the_next_write(tmp_path):
    uri = str(tmp_path)
    before = make_episode("a")
    materialise(uri, [before])
    killed = make_episode("a", seed=9)  # its frames committed, its episodes commit never happened
    merge_commit(f"{uri}/frames.lance", frames_table(killed), FRAME_KEYS, {EPISODES_PROP: '["a"]'})
    materialise(uri, [make_episode("z", seed=3)])  # an unrelated write first: "a" stays suspect
    r = materialise(uri, [before])  # the re-run of the previous content
    assert r.episodes_written == 1
    np.testing.assert_array_equal(read_episode(uri, "a").point_cloud, before.point_cloud)
    assert materialise(uri, [before]).episodes_written == 0  # consistent again: nothing more to write


def test_no_episodes_onto_a_first_write_killed_before_its_episodes_commit_is_refused(tmp_path):
    uri = str(tmp_path)  # only the frames of the dataset's first write were committed
    merge_commit(f"{uri}/frames.lance", frames_table(make_episode("a")), FRAME_KEYS, {EPISODES_PROP: '["a"]'})
    with pytest.raises(ValueError, match="nothing to materialise"):
        materialise(uri, [])


def test_extras_read_back_with_their_dtype_and_shape(tmp_path):
    ep = make_episode("a")
    ep.extras["object_poses"] = np.random.default_rng(1).normal(size=(5, 2, 7))  # float64 (T, K, 7)
    ep.extras["labels"] = np.arange(5 * 16).reshape(5, 16).astype(np.int32)
    materialise(str(tmp_path), [ep])
    back = read_episode(str(tmp_path), "a")
    for name, value in ep.extras.items():
        assert back.extras[name].dtype == value.dtype and back.extras[name].shape == value.shape, name
        np.testing.assert_array_equal(back.extras[name], value)
    assert materialise(str(tmp_path), [back]).episodes_written == 0  # the same content hash
    other = make_episode("b", seed=1)
    other.extras.update(ep.extras, object_poses=np.zeros((5, 7, 2)))  # same width, other shape
    with pytest.raises(
        InputError, match=r"object_poses: episode 'b' holds .* of shape \[7, 2\], the dataset"
    ):
        materialise(str(tmp_path), [other])


def test_an_extra_is_cast_to_its_column_in_a_dataset_written_before_extras_kept_shapes(tmp_path):
    legacy = pa.table(
        {
            "k": pa.array([0], pa.int32()),
            "object_poses": pa.FixedSizeListArray.from_arrays(pa.array(np.zeros(14, np.float32)), 14),
        }
    )
    ep = make_episode("a")
    ep.extras["object_poses"] = np.ones((5, 2, 7))
    table = frames_table(ep)
    stored = lance.write_dataset(legacy, str(tmp_path / "old.lance"))  # a float32 column, no shape
    cast = _as_legacy_extras(table, stored)
    assert cast.schema.field("object_poses").type == pa.list_(pa.float32(), 14)
    assert not cast.schema.field("object_poses").metadata
    np.testing.assert_array_equal(cast["object_poses"].combine_chunks().flatten().to_numpy(), 1.0)
    assert _as_legacy_extras(table, None) is table


def test_duplicate_ids_in_one_call_are_refused(tmp_path):
    with pytest.raises(ValueError, match="appears twice"):
        materialise(str(tmp_path), [make_episode("a"), make_episode("a", seed=1)])


def test_dataset_refs_parse_versions_and_tags():
    assert DatasetRef.parse("runs/ds@3") == DatasetRef("runs/ds", 3)
    assert DatasetRef.parse("runs/ds@gen") == DatasetRef("runs/ds", "gen")
    assert DatasetRef.parse("s3://b/p") == DatasetRef("s3://b/p")


def _padded(eid: str, real: int = 10, N: int = 16, seed: int = 0) -> Episode:
    """An episode whose frames hold ``real`` points then zero padding, rgb whole numbers 0–255."""
    ep = make_episode(eid, N=N, seed=seed)
    cloud = np.zeros_like(ep.point_cloud)
    cloud[:, :real, :3] = ep.point_cloud[:, :real, :3]
    cloud[:, :real, 3:] = np.round(np.clip(np.abs(ep.point_cloud[:, :real, 3:]) * 80, 0, 255))
    cam = cloud.copy()
    cam[:, :real, :3] += 0.5
    counts = np.full(ep.length, real, np.int32)
    return Episode(**{**ep.__dict__, "point_cloud": cloud, "point_cloud_cam": cam, "point_count": counts})


def test_clouds_are_stored_one_compressed_frame_per_row_and_read_back_bit_for_bit(tmp_path):
    odd = make_episode("odd", seed=3)  # no padding, rgb not whole numbers, a -0.0 in it
    odd.point_cloud[0, 0, 3] = -0.0
    empty = _padded("empty")  # a frame without real points, as VAO can leave
    empty.point_cloud[1], empty.point_cloud_cam[1], empty.point_count[1] = 0.0, 0.0, 0
    eps = [_padded("a"), odd, empty]
    materialise(str(tmp_path), eps)
    field = open_frames(str(tmp_path)).schema.field("point_cloud")
    assert field.type == pa.binary() and field.metadata[b"umigen.points"] == b"16"
    for ep, back in zip(eps, read_episodes(str(tmp_path), ["a", "odd", "empty"]), strict=True):
        for name in ("point_cloud", "point_cloud_cam"):
            assert getattr(back, name).tobytes() == getattr(ep, name).tobytes(), (ep.meta.episode_id, name)
    stored = open_frames(str(tmp_path)).to_table(columns=["point_cloud"], filter="episode_id = 'a'")
    assert max(len(v.as_py()) for v in stored["point_cloud"]) < 10 * 24  # 10 real points of 16, compressed


def test_a_dataset_written_with_fixed_size_clouds_keeps_its_layout(tmp_path):
    from storage.arrow_codec import EPISODES_SCHEMA, episode_row

    uri, old = str(tmp_path), _padded("old")
    lance.write_dataset(frames_table(old, compact=False), f"{uri}/frames.lance")
    row = episode_row(old, None, 1, "0" * 64)
    lance.write_dataset(pa.Table.from_pylist([row], schema=EPISODES_SCHEMA), f"{uri}/episodes.lance")
    materialise(uri, [_padded("new", seed=1)])
    assert pa.types.is_fixed_size_list(open_frames(uri).schema.field("point_cloud").type)
    for ep in (old, _padded("new", seed=1)):
        np.testing.assert_array_equal(read_episode(uri, ep.meta.episode_id).point_cloud, ep.point_cloud)
