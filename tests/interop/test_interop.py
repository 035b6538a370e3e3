"""Exports that LeRobot's and DP3's own readers load unchanged, in either frame, and imports back."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from flows.cli import app
from storage import read_episodes
from tests.interop.readers import dp3, lerobot, needs_dp3, needs_lerobot
from umigen.io.dp3_zarr import dense_clouds


def run(*args: str) -> str:
    r = CliRunner().invoke(app, list(args))
    assert r.exit_code == 0, r.output
    return r.output


def fails(*args: str) -> str:
    r = CliRunner().invoke(app, list(args))
    assert r.exit_code == 2, r.output
    return r.output


@needs_lerobot
@pytest.mark.parametrize("frame", ["base", "cam"])
def test_lerobot_loads_an_export_with_the_point_cloud_as_a_feature(small, tmp_path, frame):
    out = tmp_path / "missing" / "parent" / "lerobot"
    run(
        "data",
        "export",
        f"{small.generated}@kiwi",
        "--format",
        "lerobot",
        "--frame",
        frame,
        "--out",
        str(out),
        "--fps",
        "15",
    )
    seen = lerobot("read", out)
    episodes = read_episodes(small.generated)
    assert seen["episodes"] == len(episodes) and seen["frames"] == sum(e.length for e in episodes)
    assert seen["fps"] == 15
    assert seen["shapes"]["observation.point_cloud"] == [episodes[0].num_points, 6]
    assert seen["shapes"]["observation.state"] == [10] and seen["shapes"]["action"] == [10]
    assert {"observation.point_cloud", "observation.state", "action", "observation.cam_pose"} <= set(
        seen["stats_keys"]
    )
    assert seen["tasks"][0] == episodes[0].meta.task
    first = episodes[0]
    expected = dense_clouds(first)[0] if frame == "base" else first.point_cloud_cam[0, : first.point_count[0]]
    np.testing.assert_allclose(np.asarray(seen["first_cloud"])[: len(expected)], expected, atol=1e-6)
    np.testing.assert_allclose(seen["last_state"], episodes[-1].agent_pos[-1], atol=1e-6)
    made = json.loads((out / "meta" / "umigen.json").read_text())
    assert made["frame"] == frame and made["source_version"] == 1 and made["source_ref"].endswith("@kiwi")
    assert made["spec_hashes"] == sorted({e.meta.spec_hash for e in episodes})


@needs_lerobot
def test_a_dataset_lerobot_wrote_imports_as_episodes(tmp_path):
    root = tmp_path / "made-by-lerobot"
    assert lerobot("write", root) == {"frames": 10, "episodes": 2}
    output = run("data", "import", str(root), "--format", "lerobot", "--out", str(tmp_path / "ds"))
    assert "2 episodes (2 written)" in output
    episodes = read_episodes(str(tmp_path / "ds"))
    assert [e.length for e in episodes] == [4, 6]
    assert [e.meta.task for e in episodes] == ["push 4", "push 6"]
    assert episodes[1].point_cloud.shape == (6, 64, 6)
    np.testing.assert_array_equal(episodes[1].agent_pos[:, 0], np.arange(6))
    np.testing.assert_allclose(episodes[1].timestamp_s, np.arange(6) / 15, atol=1e-6)


@needs_dp3
@pytest.mark.parametrize("frame", ["base", "cam"])
def test_dp3s_replay_buffer_reads_an_export_in_either_frame(small, tmp_path, frame):
    out = tmp_path / "new" / "demo.zarr"
    run("data", "export", small.generated, "--format", "dp3-zarr", "--frame", frame, "--out", str(out))
    seen = dp3(out)
    episodes = read_episodes(small.generated)
    assert seen["episodes"] == len(episodes)
    assert seen["episode_ends"] == np.cumsum([e.length for e in episodes]).tolist()
    assert seen["shapes"]["point_cloud"] == [episodes[0].length, episodes[0].num_points, 6]
    first = episodes[0]
    clouds = dense_clouds(first) if frame == "base" else None
    if clouds is None:
        index = np.arange(first.num_points)[None] % first.point_count[:, None]
        clouds = np.take_along_axis(first.point_cloud_cam, index[..., None], axis=1)
    assert seen["first_xyz_sum"] == pytest.approx(float(clouds[..., :3].astype(np.float64).sum()), rel=1e-6)
    attrs = seen["attrs"]["umigen"]
    assert attrs["frame"] == frame and attrs["source"] == small.generated and attrs["source_version"] == 1
    assert attrs["spec_hashes"] == sorted({e.meta.spec_hash for e in episodes})


@pytest.mark.parametrize("format", ["lerobot", "dp3-zarr"])
def test_an_export_imports_back_with_its_ids_metadata_and_arrays(small, tmp_path, format):
    out = tmp_path / "export"
    run("data", "export", small.generated, "--format", format, "--out", str(out))
    run("data", "import", str(out), "--format", format, "--out", str(tmp_path / "back"), "--tag", "back")
    before, after = read_episodes(small.generated), read_episodes(f"{tmp_path / 'back'}@back")
    assert [e.meta for e in after] == [e.meta for e in before]
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(b.point_cloud, dense_clouds(a))
        np.testing.assert_array_equal(b.agent_pos, a.agent_pos)
        np.testing.assert_array_equal(b.action, a.action)


def test_a_camera_frame_lerobot_export_imports_back_in_the_base_frame(small, tmp_path):
    out = tmp_path / "cam"
    run("data", "export", small.generated, "--format", "lerobot", "--frame", "cam", "--out", str(out))
    run("data", "import", str(out), "--out", str(tmp_path / "back"))
    a, b = read_episodes(small.generated)[0], read_episodes(str(tmp_path / "back"))[0]
    np.testing.assert_allclose(b.point_cloud[..., :3], dense_clouds(a)[..., :3], atol=1e-5)


def test_bad_exports_and_imports_are_one_line_naming_no_temporary_file(small, tmp_path):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    for fmt in ("lerobot", "dp3-zarr"):
        line = fails("data", "export", small.generated, "--format", fmt, "--out", str(tmp_path / "taken"))
        assert "exists and is not a" in line and ".taken." not in line
    assert (tmp_path / "taken" / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]  # no temporary folder left
    assert "--format: expected lerobot or dp3-zarr" in fails(
        "data", "export", small.generated, "--format", "hdf5", "-o", str(tmp_path / "x")
    )
    assert "--frame: expected base or cam" in fails(
        "data", "export", small.generated, "--frame", "ee", "-o", str(tmp_path / "x")
    )
    missing = fails("data", "export", small.recorded, "--episode", "zz", "-o", str(tmp_path / "x"))
    assert "--episode: no episode 'zz'" in missing
    assert "meta/info.json: <file>: missing" in fails(
        "data", "import", str(tmp_path / "taken"), "--out", str(tmp_path / "y")
    )
    zarr = tmp_path / "cam.zarr"
    run("data", "export", small.generated, "--frame", "cam", "--out", str(zarr))
    assert "camera-frame clouds without camera poses" in fails(
        "data", "import", str(zarr), "--format", "dp3-zarr", "--out", str(tmp_path / "y")
    )
    assert not (tmp_path / "y").exists() and not (tmp_path / "x").exists()
