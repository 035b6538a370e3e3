"""RealSense bag → session folder, against the fixture bags' ground truth (tests/fixtures/realsense/).

The fixtures were recorded by ``make_fixture_bag.py`` with pyrealsense2 2.57 (ROS1 bags with pose);
they are played back here with whatever pyrealsense2 the project installs.
"""

from __future__ import annotations

import csv
import shutil
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pyrealsense2 as rs
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from schemas.errors import InputError
from schemas.session import SessionManifest
from umigen.geometry.camera import deproject_depth
from umigen.io.realsense_bag import bag_to_session
from umigen.io.session_folder import read_session

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "realsense"


@pytest.fixture(scope="module")
def truth() -> dict[str, np.ndarray]:
    with np.load(FIXTURES / "session.npz") as npz:
        return dict(npz)


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return bag_to_session(FIXTURES / "session.bag", tmp_path_factory.mktemp("rs") / "s", task="pick")


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=np.float64)


def manifest(root: Path) -> SessionManifest:
    return SessionManifest.model_validate_json((root / "session.json").read_text())


def write_poses_csv(path: Path, truth: dict[str, np.ndarray], shift_s: float = 0.0) -> None:
    table = np.column_stack(
        [
            truth["pose_timestamp_ms"] / 1000.0 + shift_s,
            truth["pose_translation"],
            truth["pose_rotation_xyzw"],
        ]
    )
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["timestamp_s", "tx", "ty", "tz", "qx", "qy", "qz", "qw"])
        writer.writerows([repr(float(v)) for v in row] for row in table)


def test_every_depth_frame_is_read_exactly_once(session: Path, truth: dict[str, np.ndarray]) -> None:
    header, frames = read_csv(session / "frames.csv")
    assert header == ["frame", "timestamp_s"]
    n = len(truth["depth"])
    np.testing.assert_array_equal(frames[:, 0], np.arange(n))
    np.testing.assert_allclose(frames[:, 1], truth["depth_timestamp_ms"] / 1000.0, rtol=0, atol=1e-6)
    assert sorted(p.name for p in (session / "depth").iterdir()) == [f"{i:06d}.png" for i in range(n)]
    for i in range(n):
        depth = np.array(Image.open(session / "depth" / f"{i:06d}.png"))
        assert depth.dtype == np.uint16
        np.testing.assert_array_equal(depth, truth["depth"][i])


def test_color_is_written_per_depth_frame(session: Path, truth: dict[str, np.ndarray]) -> None:
    n = len(truth["depth"])
    assert sorted(p.name for p in (session / "color").iterdir()) == [f"{i:06d}.png" for i in range(n)]
    for i in range(n):
        np.testing.assert_array_equal(
            np.array(Image.open(session / "color" / f"{i:06d}.png")), truth["color"][i]
        )
    assert not (session / "color-raw").exists()


def test_poses_are_the_pose_stream(session: Path, truth: dict[str, np.ndarray]) -> None:
    header, poses = read_csv(session / "poses.csv")
    assert header == ["timestamp_s", "tx", "ty", "tz", "qx", "qy", "qz", "qw"]
    assert len(poses) == len(truth["pose_timestamp_ms"])  # every pose frame, none lost at start-up
    np.testing.assert_allclose(poses[:, 0], truth["pose_timestamp_ms"] / 1000.0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(poses[:, 1:4], truth["pose_translation"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(poses[:, 4:8], truth["pose_rotation_xyzw"], rtol=0, atol=1e-7)
    R = Rotation.from_quat(poses[:, 4:8]).as_matrix()
    np.testing.assert_allclose(R, truth["T_odom_tracker"][:, :3, :3], rtol=0, atol=1e-6)
    # The poses cover every depth frame, on the same clock.
    _, frames = read_csv(session / "frames.csv")
    assert poses[0, 0] < frames[0, 1] and frames[-1, 1] < poses[-1, 0]


def test_manifest_has_depth_intrinsics_and_scale(session: Path, truth: dict[str, np.ndarray]) -> None:
    m = manifest(session)
    width, height, fx, fy, cx, cy = truth["intrinsics"]
    assert (m.intrinsics.width, m.intrinsics.height) == (width, height)
    assert np.float32(m.intrinsics.fx) == np.float32(fx) and np.float32(m.intrinsics.fy) == np.float32(fy)
    assert np.float32(m.intrinsics.cx) == np.float32(cx) and np.float32(m.intrinsics.cy) == np.float32(cy)
    assert m.intrinsics.fx == 60.45  # written as the shortest decimal of librealsense's float32
    assert m.depth_scale == 0.00025
    assert m.session_id == "session" and m.task == "pick"
    assert m.created_at == datetime.fromtimestamp(truth["depth_timestamp_ms"][0] / 1000.0, UTC)
    assert "global_time" in m.notes and "gripper.csv not written" in m.notes
    assert not (session / "gripper.csv").exists()


def test_deprojection_matches_librealsense(session: Path) -> None:
    m = manifest(session)
    raw = np.array(Image.open(session / "depth" / "000007.png"))
    depth_m = raw.astype(np.float32) * np.float32(m.depth_scale)
    points, index = deproject_depth(depth_m, m.intrinsics)
    assert len(index) == np.count_nonzero(raw) > 0

    ctx = rs.context()
    bag = str(FIXTURES / "session.bag")
    device = ctx.load_device(bag)
    try:
        profile = next(
            p
            for s in device.query_sensors()
            for p in s.get_stream_profiles()
            if p.stream_type() == rs.stream.depth
        )
        intrinsics = profile.as_video_stream_profile().get_intrinsics()
    finally:
        ctx.unload_device(bag)
    u, v = index % m.intrinsics.width, index // m.intrinsics.width
    expected = np.array(
        [
            rs.rs2_deproject_pixel_to_point(intrinsics, [float(a), float(b)], float(depth_m[b, a]))
            for a, b in zip(u, v, strict=True)
        ]
    )
    assert np.abs(points - expected).max() < 1e-4
    # The fixture is the plane z = z0 + 0.25 x - 0.15 y, up to the 0.25 mm depth quantisation.
    z0 = points[:, 2] - 0.25 * points[:, 0] + 0.15 * points[:, 1]
    assert np.ptp(z0) < 1e-3 and abs(np.median(z0) - (0.55 + 0.005 * 7)) < 2e-4


def test_output_reads_as_a_session_folder(session: Path, tmp_path: Path) -> None:
    copy = tmp_path / "s"
    shutil.copytree(session, copy)
    (copy / "gripper.csv").write_text("timestamp_s,width_m\n1718000000.0,0.08\n1718000001.0,0.02\n")
    rec = read_session(copy)
    assert rec.num_frames == 20 and rec.has_color()
    assert rec.depth_m(3).shape == (48, 64)


def test_missing_bag(tmp_path: Path) -> None:
    with pytest.raises(InputError) as err:
        bag_to_session(tmp_path / "nope.bag", tmp_path / "out")
    assert err.value.file == str(tmp_path / "nope.bag") and err.value.field == "<file>"
    assert not (tmp_path / "out").exists()


def test_not_a_recording(tmp_path: Path) -> None:
    bag = tmp_path / "junk.bag"
    bag.write_bytes(b"not a bag at all")
    with pytest.raises(InputError) as err:
        bag_to_session(bag, tmp_path / "out")
    assert err.value.field == "<file>"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.bag"]


def test_bag_without_pose_needs_poses_csv(tmp_path: Path) -> None:
    bag = tmp_path / "depth_only.bag"
    shutil.copy(FIXTURES / "depth_only.bag", bag)
    with pytest.raises(InputError) as err:
        bag_to_session(bag, tmp_path / "out")
    assert err.value.file == str(bag) and err.value.field == "pose stream"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["depth_only.bag"]


@pytest.mark.parametrize("beside", [False, True])
def test_bag_without_pose_takes_poses_csv(tmp_path: Path, truth: dict[str, np.ndarray], beside: bool) -> None:
    bag = tmp_path / "depth_only.bag"
    shutil.copy(FIXTURES / "depth_only.bag", bag)
    poses_csv = tmp_path / ("poses.csv" if beside else "tracker.csv")
    write_poses_csv(poses_csv, truth)
    out = bag_to_session(bag, tmp_path / "out", poses_csv=None if beside else poses_csv)
    _, poses = read_csv(out / "poses.csv")
    np.testing.assert_array_equal(poses, read_csv(poses_csv)[1])
    _, frames = read_csv(out / "frames.csv")
    with np.load(FIXTURES / "depth_only.npz") as npz:
        np.testing.assert_allclose(frames[:, 1], npz["depth_timestamp_ms"] / 1000.0, rtol=0, atol=1e-6)
    assert f"poses from {poses_csv.name}" in manifest(out).notes
    assert not (out / "color").exists()


def test_poses_csv_on_another_clock_is_refused(tmp_path: Path, truth: dict[str, np.ndarray]) -> None:
    poses_csv = tmp_path / "poses_relative.csv"
    write_poses_csv(poses_csv, truth, shift_s=-truth["pose_timestamp_ms"][0] / 1000.0)
    with pytest.raises(InputError) as err:
        bag_to_session(FIXTURES / "depth_only.bag", tmp_path / "out", poses_csv=poses_csv)
    assert err.value.file == str(poses_csv) and err.value.field == "timestamp_s"
    assert sorted(p.name for p in tmp_path.iterdir()) == [poses_csv.name]  # nothing half-written


def test_frame_number_gap_is_an_error_unless_allowed(tmp_path: Path, truth: dict[str, np.ndarray]) -> None:
    poses_csv = tmp_path / "poses.csv"
    write_poses_csv(poses_csv, truth)
    bag = FIXTURES / "depth_gap.bag"
    with pytest.raises(InputError) as err:
        bag_to_session(bag, tmp_path / "new" / "out", poses_csv=poses_csv)
    assert err.value.field == "depth frame numbers" and "1 frames missing (1 after 2)" in err.value.message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["poses.csv"]  # nothing left behind

    out = bag_to_session(bag, tmp_path / "out", poses_csv=poses_csv, allow_frame_gaps=True)
    assert len(read_csv(out / "frames.csv")[1]) == 6
    assert "depth stream: 1 frames missing (1 after 2)" in manifest(out).notes


def test_faster_color_is_paired_by_nearest_timestamp(tmp_path: Path, truth: dict[str, np.ndarray]) -> None:
    write_poses_csv(tmp_path / "poses.csv", truth)
    out = bag_to_session(FIXTURES / "color_60hz.bag", tmp_path / "out", poses_csv=tmp_path / "poses.csv")
    with np.load(FIXTURES / "color_60hz.npz") as npz:
        dt = np.abs(npz["color_timestamp_ms"][None, :] - npz["depth_timestamp_ms"][:, None])
        expected = npz["color"][np.argmin(dt, axis=1)]
        assert len(npz["color"]) == 2 * len(expected)
    assert sorted(p.name for p in (out / "color").iterdir()) == [f"{i:06d}.png" for i in range(len(expected))]
    for i, image in enumerate(expected):
        np.testing.assert_array_equal(np.array(Image.open(out / "color" / f"{i:06d}.png")), image)
    assert "12 frames, nearest within 5.00 ms" in manifest(out).notes


def test_unaligned_color_is_not_written(tmp_path: Path, truth: dict[str, np.ndarray]) -> None:
    write_poses_csv(tmp_path / "poses.csv", truth)
    out = bag_to_session(FIXTURES / "color_unaligned.bag", tmp_path / "out", poses_csv=tmp_path / "poses.csv")
    assert not (out / "color").exists() and not (out / "color-raw").exists()
    assert (
        "colour not written: its 32x24 stream is not aligned to the 64x48 depth stream" in manifest(out).notes
    )
    assert len(list((out / "depth").iterdir())) == 6


def test_refuses_a_non_empty_out_dir(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("mine")
    with pytest.raises(InputError) as err:
        bag_to_session(FIXTURES / "session.bag", tmp_path / "out")
    assert err.value.file == str(tmp_path / "out")
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["keep.txt"]


def test_writes_into_an_empty_out_dir(tmp_path: Path, truth: dict[str, np.ndarray]) -> None:
    write_poses_csv(tmp_path / "poses.csv", truth)
    (tmp_path / "out").mkdir()
    out = bag_to_session(FIXTURES / "depth_only.bag", tmp_path / "out", poses_csv=tmp_path / "poses.csv")
    assert sorted(p.name for p in out.iterdir()) == ["depth", "frames.csv", "poses.csv", "session.json"]


def test_missing_poses_csv_is_refused_before_reading(tmp_path: Path) -> None:
    with pytest.raises(InputError) as err:
        bag_to_session(FIXTURES / "depth_only.bag", tmp_path / "out", poses_csv=tmp_path / "nope.csv")
    assert err.value.file == str(tmp_path / "nope.csv")
    assert not any(tmp_path.iterdir())


def test_invalid_session_id(tmp_path: Path) -> None:
    with pytest.raises(InputError) as err:
        bag_to_session(FIXTURES / "session.bag", tmp_path / "out", session_id="has space")
    assert err.value.field == "session_id"
    assert not (tmp_path / "out").exists()
