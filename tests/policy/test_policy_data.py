"""Lance dataset versions → sequence windows → batches, against the toy dataset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest

from schemas import InputError
from storage import materialise
from tests.policy.support import tiny_dp3, tiny_idp3, tiny_train
from tests.policy.toy import FAR, PAD, write_toy_dataset
from umigen.policy.data import TrainingData, open_frames, parse_dataset
from umigen.policy.factory import make_processor
from umigen.policy.windows import BatchSampler, sequence_windows


def _data(uri: str, tmp_path: Path, **kw: object) -> TrainingData:
    config = tiny_train(uri, tmp_path, **kw)
    return TrainingData(config, make_processor(config.policy))


def test_parse_dataset_versions_and_tags() -> None:
    assert parse_dataset("data/ds") == ("data/ds", None)
    assert parse_dataset("data/ds@3") == ("data/ds", 3)
    assert parse_dataset("s3://bucket/ds@gen-v2") == ("s3://bucket/ds", "gen-v2")
    assert parse_dataset("s3://user@host/ds") == ("s3://user@host/ds", None)


def test_versions_select_rows(toy_uri: str) -> None:
    assert open_frames(f"{toy_uri}@1").count_rows() == open_frames(f"{toy_uri}@v1").count_rows()
    assert open_frames(toy_uri).count_rows() > open_frames(f"{toy_uri}@1").count_rows()
    with pytest.raises(InputError, match="version 'nope' not found"):
        open_frames(f"{toy_uri}@nope")


def test_windows_pad_at_episode_edges_like_diffusion_policy() -> None:
    win = sequence_windows(np.array([0, 5]), np.array([5, 3]), horizon=4, pad_before=1, pad_after=2)
    # episode 0 (positions 0..4): starts -1..3; episode 1 (5..7): starts -1..1
    assert win.tolist()[:2] == [[0, 0, 1, 2], [0, 1, 2, 3]]
    assert win.tolist()[4] == [3, 4, 4, 4]
    assert win.tolist()[5:] == [[5, 5, 6, 7], [5, 6, 7, 7], [6, 7, 7, 7]]
    assert len(win) == 8


def test_batch_sampler_is_a_function_of_seed_and_step() -> None:
    s = BatchSampler(10, 4, seed=1)
    assert s.steps_per_epoch == 2
    epoch0 = np.concatenate([s.indices(0), s.indices(1)])
    assert len(set(epoch0.tolist())) == 8
    np.testing.assert_array_equal(BatchSampler(10, 4, seed=1).indices(3), s.indices(3))
    assert not np.array_equal(s.indices(2), s.indices(0))


def test_batches_follow_episode_order_and_shape_meta(toy_uri: str, tmp_path: Path) -> None:
    data = _data(f"{toy_uri}@v1", tmp_path)
    assert data.index.episode_ids == [f"ep{e:03d}" for e in range(6)]
    assert data.source_points == 96
    batch = data.batch(0)
    assert batch["obs"]["point_cloud"].shape == (16, 2, 32, 3)
    assert batch["obs"]["agent_pos"].shape == (16, 2, 10)
    assert batch["action"].shape == (16, 8, 10)
    # rows were written shuffled: sorted frames of one episode move the ee by the previous action
    ep = slice(data.index.starts[0], data.index.starts[0] + data.index.lengths[0])
    np.testing.assert_allclose(data.state[ep][1:, :3], data.action[ep][:-1, :3], atol=1e-6)
    # obs clouds come from the real points only (the last PAD rows of each frame are zeros)
    assert not np.any(np.all(batch["obs"]["point_cloud"].numpy() == 0, axis=-1))
    counts = data.ds.to_table(columns=["point_count"])["point_count"].to_numpy()
    assert np.all(counts <= data.source_points - PAD)


def test_memory_and_lance_loaders_give_the_same_batches(toy_uri: str, tmp_path: Path) -> None:
    mem, lan = _data(toy_uri, tmp_path), _data(toy_uri, tmp_path, loader="lance")
    assert lan.points is None
    for step in (0, 5):
        a, b = mem.batch(step), lan.batch(step)
        np.testing.assert_array_equal(a["obs"]["point_cloud"], b["obs"]["point_cloud"])
        np.testing.assert_array_equal(a["action"], b["action"])
    lim_m, lim_l = mem.limits(True), lan.limits(True)
    np.testing.assert_allclose(lim_m["point_cloud"][0], lim_l["point_cloud"][0])


def test_camera_frame_reads_the_cameras_own_view_and_front_its_column(toy_uri: str, tmp_path: Path) -> None:
    cam = _data(toy_uri, tmp_path, policy=tiny_idp3(depth_range_m=(0.01, 2.0), voxel_m=0.0))
    assert cam.column == "wrist_view_cam"  # a simulator collection's uncropped view
    points = cam.batch(0)["obs"]["point_cloud"].numpy()
    assert np.all((points[..., 2] > 0) & (points[..., 2] < 2.0))  # in front of the camera; floor clipped
    # a dataset without the view (an ingested session) gives its point_cloud_cam, the camera's view there
    plain = write_toy_dataset(tmp_path / "plain", episodes=2, view=False)
    assert _data(plain, tmp_path, policy=tiny_idp3()).column == "point_cloud_cam"
    front = _data(toy_uri, tmp_path, policy=tiny_dp3(camera="front"))
    assert front.column == "front_point_cloud"


def test_idp3_draws_every_batchs_points_anew_and_reproducibly(toy_uri: str, tmp_path: Path) -> None:
    data = _data(toy_uri, tmp_path, policy=tiny_idp3(voxel_m=0.0))
    # prepared once, clipped to [0.01, 0.5] m: the floor is gone (and, near the end, the sphere's far side)
    assert data.points.shape[1:] == (96, 3) and data.kept.max() == 96 - PAD - FAR
    kept = data.points[np.arange(96)[None, :] < data.kept[:, None]]
    assert np.all((kept[:, 2] >= 0.01) & (kept[:, 2] <= 0.5))
    windows = data.windows[data.sampler.indices(0)][:, :2].reshape(-1)
    a, b = data.clouds(windows, step=0), data.clouds(windows, step=1)
    np.testing.assert_array_equal(a, data.clouds(windows, step=0))  # a function of (seed, step)
    assert not np.array_equal(a, b)  # the same frames draw other points at another step
    # each draw is 32 distinct kept points of its frame
    for k in range(3):
        frame = {tuple(p) for p in data.points[windows[k], : data.kept[windows[k]]]}
        assert len({tuple(p) for p in a[k]}) == 32 and {tuple(p) for p in a[k]} <= frame
    lance_loaded = _data(toy_uri, tmp_path, policy=tiny_idp3(voxel_m=0.0), loader="lance")
    np.testing.assert_array_equal(
        lance_loaded.batch(3)["obs"]["point_cloud"], data.batch(3)["obs"]["point_cloud"]
    )


def test_episode_selection_and_bad_input(toy_uri: str, tmp_path: Path) -> None:
    data = _data(toy_uri, tmp_path, episodes=["ep001", "ep003"])
    assert data.index.episode_ids == ["ep001", "ep003"]
    with pytest.raises(InputError, match="episode_id: episodes not in the dataset"):
        _data(toy_uri, tmp_path, episodes=["nope"])
    with pytest.raises(InputError, match="agent_pos: has 10 values per frame, the policy expects 7"):
        _data(toy_uri, tmp_path, policy=tiny_dp3(state_dim=7))


def _as_episodes(uri: str) -> list:
    """The toy dataset's episodes (its fixed-size clouds) as ``schemas.Episode``s, ordered by frame."""
    from schemas import Episode, EpisodeMeta

    table = open_frames(uri).to_table().sort_by([("episode_id", "ascending"), ("frame", "ascending")])
    out = []
    for eid in sorted(set(table["episode_id"].to_pylist())):
        rows = table.filter(pc.equal(table["episode_id"], eid))
        cloud, cam = (
            rows[c].combine_chunks().flatten().to_numpy().reshape(rows.num_rows, -1, 6)
            for c in ("point_cloud", "point_cloud_cam")
        )
        out.append(
            Episode(
                meta=EpisodeMeta(episode_id=eid),
                point_cloud=cloud,
                point_cloud_cam=cam,
                cam_pose=rows["cam_pose"].combine_chunks().flatten().to_numpy().reshape(-1, 7),
                point_count=rows["point_count"].to_numpy().astype(np.int32),
                agent_pos=np.stack(rows["agent_pos"].to_numpy(zero_copy_only=False)).astype(np.float32),
                action=np.stack(rows["action"].to_numpy(zero_copy_only=False)).astype(np.float32),
            )
        )
    return out


def test_a_dataset_storage_wrote_compact_trains_on_the_same_batches(toy_uri: str, tmp_path: Path) -> None:
    compact = str(tmp_path / "compact")
    materialise(compact, _as_episodes(toy_uri))
    assert open_frames(compact).schema.field("point_cloud").type == pa.binary()
    a, b = _data(toy_uri, tmp_path / "a"), _data(compact, tmp_path / "b")
    assert a.source_points == b.source_points
    np.testing.assert_array_equal(a.points, b.points)
    lance_loader = _data(compact, tmp_path / "c", loader="lance")
    for step in (0, 3):
        want, got = a.batch(step)["obs"]["point_cloud"], lance_loader.batch(step)["obs"]["point_cloud"]
        np.testing.assert_array_equal(want.numpy(), got.numpy())


def test_camera_frame_clouds_stored_against_the_base_ones_train_alike(tmp_path: Path) -> None:
    fixed = write_toy_dataset(tmp_path / "toy", episodes=3, view=False)
    compact = str(tmp_path / "compact")
    materialise(compact, _as_episodes(fixed))
    policy = tiny_idp3(depth_range_m=(0.05, 1.0))
    a, b = _data(fixed, tmp_path / "a", policy=policy), _data(compact, tmp_path / "b", policy=policy)
    assert b.column == "point_cloud_cam" and "cam_pose" in b.cloud_columns
    np.testing.assert_array_equal(a.points, b.points)
