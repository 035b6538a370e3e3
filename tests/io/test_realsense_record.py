"""``umigen record``: sessions recorded from librealsense devices (the fixture bag played back, a software
device fed with its frames) ingest to the same episode as the bag itself; a recorder killed mid-session
leaves a session that ingests up to its last complete frame; gripper sources; what the SDK can drive."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from schemas.calibration import Calibration
from schemas.errors import InputError
from schemas.transform import Transform
from umigen.calibration import calibrate_session
from umigen.io.gripper_sources import FileGripper, KeyboardGripper, Mapping, SerialGripper, gripper_source
from umigen.io.realsense_bag import bag_to_session
from umigen.io.realsense_devices import connected_devices, sdk_drives
from umigen.io.realsense_record import playback_source, record, reproject_color
from umigen.io.session_folder import read_session, write_calibration

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "realsense"
BAG = FIXTURES / "session.bag"
FIELDS = (
    "point_cloud",
    "point_count",
    "point_cloud_cam",
    "agent_pos",
    "action",
    "ee_pose",
    "cam_pose",
    "gripper",
)


@pytest.fixture(scope="module")
def truth() -> dict[str, np.ndarray]:
    with np.load(FIXTURES / "session.npz") as npz:
        return dict(npz)


@pytest.fixture(scope="module")
def extras(tmp_path_factory, truth) -> tuple[Path, Path]:
    """A gripper.csv covering the fixture's frames and a calibration (a T265 35 mm above the camera)."""
    root = tmp_path_factory.mktemp("extras")
    t = truth["depth_timestamp_ms"] / 1000.0
    gripper = root / "gripper.csv"
    np.savetxt(gripper, np.column_stack([[t[0] - 0.1, t[-1] + 0.1], [0.08, 0.02]]), fmt="%.6f", delimiter=",",
               header="timestamp_s,width_m", comments="")  # fmt: skip
    T_tracker_cam = np.eye(4)
    T_tracker_cam[:3, 3] = [0.0, -0.035, 0.0]
    cal = Calibration(
        T_tracker_cam=Transform.from_array(T_tracker_cam),
        T_base_odom=Transform.from_array(np.diag([1.0, -1.0, -1.0, 1.0])),
        T_tracker_ee=Transform.identity(),
    )
    return gripper, write_calibration(root / "calibration.yaml", cal)


def episode(session: Path, calibration: Path):
    rec = read_session(session, calibration)
    return rec, calibrate_session(rec)


@pytest.fixture(scope="module")
def from_bag(tmp_path_factory, extras):
    """The bag converted directly (the reference), with the gripper added."""
    out = bag_to_session(BAG, tmp_path_factory.mktemp("bag") / "session", task="pick")
    (out / "gripper.csv").write_bytes(extras[0].read_bytes())
    return episode(out, extras[1])[1]


def assert_same_frames(a, b, n: int | None = None) -> None:
    """The first ``n`` frames (default: all) are equal; a shorter episode's last action holds its own
    pose instead of reaching the next frame's, so only the actions before it compare."""
    n = n if n is not None else a.length
    for name in FIELDS:
        m = n - 1 if name == "action" and n < b.length else n
        np.testing.assert_allclose(
            getattr(a, name)[:m], getattr(b, name)[:m], rtol=0, atol=1e-6, err_msg=name
        )
    np.testing.assert_array_equal(a.timestamp_s[:n], b.timestamp_s[:n])


def test_a_recording_of_the_played_back_bag_ingests_to_the_bags_episode(tmp_path, extras, from_bag):
    shown: list[list[str]] = []
    with playback_source(BAG) as source:
        session = record(
            tmp_path / "rec", source, FileGripper(extras[0]), session_id="session", task="pick",
            tick=lambda stats: shown.append(stats.lines()),
        )  # fmt: skip
    counters = "\n".join(shown[-1])  # the live display's last lines
    assert "depth:     20 frames" in counters and "pose:    135 frames" in counters
    assert "0 dropped  confidence 3 (lowest 3)" in counters and "written: 20 frames" in counters
    rec, recorded = episode(session, extras[1])
    assert rec.manifest.recording.complete and rec.manifest.recording.stopped_by == "end of playback"
    assert rec.cut_short is None and recorded.length == from_bag.length == 20
    assert_same_frames(recorded, from_bag)
    confidence = np.loadtxt(session / "pose_confidence.csv", delimiter=",", skiprows=1)
    assert len(confidence) == 135 and set(confidence[:, 1]) == {3.0}


def software_recording(out: Path, gripper: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "tests.io.software_recording", str(out), str(gripper)],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def rows(path: Path) -> int:
    return max(0, len(path.read_text().splitlines()) - 1) if path.is_file() else 0


def test_a_software_device_recording_ingests_to_the_bags_episode(tmp_path, extras, from_bag):
    assert software_recording(tmp_path / "rec", extras[0]).wait(timeout=120) == 0
    rec, recorded = episode(tmp_path / "rec", extras[1])
    assert rec.manifest.recording.complete and rec.manifest.recording.stopped_by == "source finished"
    assert_same_frames(recorded, from_bag)


def test_a_killed_recorder_leaves_a_session_that_ingests_up_to_its_last_complete_frame(
    tmp_path, extras, from_bag
):
    child = software_recording(tmp_path / "rec", extras[0])
    deadline = time.monotonic() + 60
    while rows(tmp_path / "rec" / "frames.csv") < 8 and time.monotonic() < deadline:
        time.sleep(0.01)
    child.send_signal(signal.SIGKILL)
    child.wait()
    written = rows(tmp_path / "rec" / "frames.csv")
    assert 8 <= written < 20  # killed mid-session
    rec, recorded = episode(tmp_path / "rec", extras[1])
    assert not rec.manifest.recording.complete and rec.cut_short.startswith("recording cut short")
    # Every frame whose poses arrived is kept: the poses run 20 ms ahead of the last depth frame at most.
    assert written - 1 <= recorded.length <= written
    assert_same_frames(recorded, from_bag, recorded.length)


def test_a_csv_line_cut_by_a_kill_is_left_out(tmp_path, extras):
    with playback_source(BAG) as source:
        session = record(tmp_path / "rec", source, FileGripper(extras[0]), session_id="session", task="pick")
    manifest = (session / "session.json").read_text().replace('"complete": true', '"complete": false')
    (session / "session.json").write_text(manifest)
    with (session / "poses.csv").open("a") as fh:
        fh.write("1718000000.66,0.08")  # the line being written when the process died
    rec = read_session(session, extras[1])
    assert rec.num_frames == 20 and len(rec.pose_timestamps_s) == 135
    (session / "session.json").write_text(manifest.replace('"complete": false', '"complete": true'))
    with pytest.raises(InputError, match=r"poses.csv: line 137: expected 8 values, got 2"):
        read_session(session, extras[1])  # a complete session's file is never trimmed


def test_recording_refuses_a_folder_that_holds_something(tmp_path, extras):
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "keep.txt").write_text("data")
    with playback_source(BAG) as source, pytest.raises(InputError, match="already exists and is not empty"):
        record(tmp_path / "rec", source, FileGripper(extras[0]), session_id="s", task="pick")
    assert (tmp_path / "rec" / "keep.txt").read_text() == "data"


def test_a_bag_without_pose_stream_needs_a_poses_file(tmp_path, extras):
    with playback_source(FIXTURES / "depth_only.bag") as source, pytest.raises(InputError, match="--poses"):
        record(tmp_path / "rec", source, FileGripper(extras[0]), session_id="s", task="pick")


# --- gripper sources ------------------------------------------------------------------------------------


def collect_samples(source, action, wait_s: float = 0.3) -> list[tuple[float, float]]:
    samples: list[tuple[float, float]] = []
    source.start(lambda t, w: samples.append((t, w)))
    action()
    time.sleep(wait_s)
    source.stop()
    return samples


def test_a_serial_line_gives_mapped_widths_stamped_on_the_host_clock():
    master, slave = os.openpty()
    source = SerialGripper(os.ttyname(slave), 115200, Mapping(offset=0.0, scale=0.001))
    before = time.time()
    samples = collect_samples(source, lambda: os.write(master, b"85\n40.5\nnoise\n0\n"))
    assert [w for _, w in samples] == pytest.approx([0.085, 0.0405, 0.0])
    assert all(before <= t <= time.time() for t, _ in samples) and source.bad_lines == 1
    os.close(master)


def test_the_space_bar_toggles_the_gripper_as_a_step():
    read, write = os.pipe()
    with os.fdopen(read, "rb", buffering=0) as stream:
        source = KeyboardGripper(stream, open_m=0.08, closed_m=0.01)
        samples = collect_samples(source, lambda: os.write(write, b"x "))
    os.close(write)
    widths = [w for _, w in samples]
    assert widths == [0.08, 0.08, 0.01, 0.01]  # open at start, the step (old 1 ms before new), held at stop
    assert samples[2][0] - samples[1][0] == pytest.approx(0.001, abs=1e-6)


def test_gripper_specs_are_checked():
    assert isinstance(gripper_source("keyboard"), KeyboardGripper)
    with pytest.raises(InputError, match="--gripper: expected serial:PORT"):
        gripper_source("usb")
    with pytest.raises(InputError, match="baud rate must be a number"):
        gripper_source("serial:/dev/null@fast")


# --- the SDK and the devices ------------------------------------------------------------------------------


def test_l515_and_t265_need_librealsense_2_53_or_older():
    assert sdk_drives("L500", (2, 53, 1)) and sdk_drives("T200", (2, 50, 0))
    assert not sdk_drives("L500", (2, 54, 1)) and not sdk_drives("T200", (2, 59, 1))
    assert sdk_drives("D400", (2, 59, 1))


def test_a_device_on_usb_that_the_sdk_cannot_drive_is_named_with_the_reason(tmp_path):
    for name, ids in {"2-1": ("8086", "0b64"), "2-2": ("8087", "0b37"), "2-3": ("1d6b", "0002")}.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "idVendor").write_text(ids[0] + "\n")
        (tmp_path / name / "idProduct").write_text(ids[1] + "\n")
    found = connected_devices(usb_root=tmp_path)
    assert [(d.name, d.drivable) for d in found] == [
        ("Intel RealSense L515", False),
        ("Intel RealSense T265", False),
    ]
    assert all("dropped the" in d.reason and "2.53.1" in d.reason for d in found) or sdk_drives("L500")


def test_colour_reprojected_onto_depth():
    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    color = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    depth = np.full((48, 64), 0.5)
    depth[0, 0] = 0.0
    same = reproject_color(depth, K, color, K, np.eye(4))
    np.testing.assert_array_equal(same[depth > 0], color[depth > 0])
    assert not same[0, 0].any()
    shifted = np.eye(4)
    shifted[0, 3] = 0.01  # the colour camera sees every point 1 cm further right: 1 px at 0.5 m
    moved = reproject_color(depth, K, color, K, shifted)
    np.testing.assert_array_equal(moved[5:40, 5:40], color[5:40, 6:41])
