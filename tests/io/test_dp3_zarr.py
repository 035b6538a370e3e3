"""DP3 / DemoGen zarr export: episodes round-trip, padding never becomes points, nothing else is replaced."""

from __future__ import annotations

import numpy as np
import pytest
import zarr

from schemas import Episode, EpisodeMeta, InputError
from umigen.io.dp3_zarr import read_dp3_zarr, umigen_attrs, write_dp3_zarr


def episode(eid: str, counts: list[int], n: int = 8, seed: int = 0) -> Episode:
    rng = np.random.default_rng(seed)
    T = len(counts)
    cloud = rng.normal(size=(T, n, 6)).astype(np.float32)
    for t, c in enumerate(counts):
        cloud[t, c:] = 0.0  # padding
    return Episode(
        meta=EpisodeMeta(episode_id=eid, task="toy"),
        point_cloud=cloud,
        point_count=np.asarray(counts, dtype=np.int32),
        agent_pos=rng.normal(size=(T, 7)).astype(np.float32),
        action=rng.normal(size=(T, 10)).astype(np.float32),
    )


def test_episodes_round_trip_and_padding_is_filled_with_real_points(tmp_path):
    full, padded = episode("a", [8, 8]), episode("b", [8, 3, 5], seed=1)
    path = write_dp3_zarr(tmp_path / "out.zarr", [full, padded])
    back = read_dp3_zarr(path)
    assert [e.length for e in back] == [2, 3]
    np.testing.assert_array_equal(back[0].point_cloud, full.point_cloud)
    np.testing.assert_array_equal(back[1].action, padded.action)
    for t, count in enumerate(padded.point_count):
        written = back[1].point_cloud[t]
        real = padded.point_cloud[t, :count]
        np.testing.assert_array_equal(written[:count], real)
        assert all((real == p).all(axis=1).any() for p in written)  # every point is a real one


def test_a_frame_without_real_points_is_refused(tmp_path):
    with pytest.raises(InputError, match="b: point_count: frame 1 has no real point"):
        write_dp3_zarr(tmp_path / "out.zarr", [episode("b", [4, 0])])
    assert not (tmp_path / "out.zarr").exists()


def test_an_existing_zarr_is_replaced_but_any_other_folder_is_refused(tmp_path):
    path = write_dp3_zarr(tmp_path / "out.zarr", [episode("a", [8, 8])])
    write_dp3_zarr(path, [episode("a", [8, 8, 8])])
    assert [e.length for e in read_dp3_zarr(path)] == [3]
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("important")
    with pytest.raises(InputError, match="is not a DP3 zarr"):
        write_dp3_zarr(other, [episode("a", [8])])
    assert (other / "keep.txt").read_text() == "important"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left


@pytest.mark.parametrize(
    ("array", "value", "message"),
    [
        ("data/state", np.zeros(4, np.float32), r"data/state: expected \(T, D\), got \(4,\)"),
        ("data/point_cloud", np.zeros((4, 8, 4), np.float32), r"data/point_cloud: expected \(T, N, 3 or 6\)"),
        ("meta/episode_ends", np.array([2.5, 4.0]), "meta/episode_ends: expected integer"),
    ],
)
def test_a_badly_shaped_array_is_one_line_naming_it(tmp_path, array, value, message):
    path = write_dp3_zarr(tmp_path / "in.zarr", [episode("a", [8, 8]), episode("b", [8, 8], seed=1)])
    root = zarr.open_group(str(path), mode="a", zarr_format=2)
    del root[array]
    root[array] = value
    with pytest.raises(InputError, match=f"in.zarr: {message}"):
        read_dp3_zarr(path)


def test_a_group_where_an_array_belongs_is_one_line_naming_it(tmp_path):
    path = write_dp3_zarr(tmp_path / "in.zarr", [episode("a", [8, 8])])
    root = zarr.open_group(str(path), mode="a", zarr_format=2)
    del root["data/state"]
    root.require_group("data/state")
    with pytest.raises(InputError, match=r"in\.zarr: data/state: a group, not an array"):
        read_dp3_zarr(path)


def test_umigen_attributes_are_what_an_export_wrote_and_empty_when_not_ours(tmp_path):
    path = write_dp3_zarr(tmp_path / "in.zarr", [episode("a", [8, 8])], attrs={"source": "s"})
    assert umigen_attrs(path) == {"frame": "base", "source": "s"}
    zarr.open_group(str(path), mode="a", zarr_format=2).attrs["umigen"] = 3  # another tool's value
    assert umigen_attrs(path) == {}
