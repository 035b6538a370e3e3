"""Run ``umigen.io.realsense_record.record`` on a librealsense ``software_device`` fed with the
``session.bag`` fixture's frames (its ``.npz`` ground truth), ``PACE_S`` apart, in time order.

Used by tests/io/test_realsense_record.py as a child process that gets killed mid-recording::

    python -m tests.io.software_recording OUT_DIR GRIPPER_CSV
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyrealsense2 as rs

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures" / "realsense"))
import make_fixture_bag as fixture

from umigen.io.gripper_sources import FileGripper
from umigen.io.realsense_record import DeviceSource, record

PACE_S = 0.05
FIXTURE = Path(fixture.HERE) / "session.npz"


def software_device() -> tuple[rs.software_device, dict]:
    """A device with the fixture's depth, colour and pose streams; returns it and its (sensor, profile)s."""
    dev = rs.software_device()
    dev.register_info(rs.camera_info.name, "UMIGen software device")
    depth = dev.add_sensor("Depth")
    depth_profile = depth.add_video_stream(
        fixture.video_stream(rs.stream.depth, rs.format.z16, 2, 0, fixture.DEPTH_FPS, 1.0)
    ).as_video_stream_profile()
    depth.add_read_only_option(rs.option.depth_units, fixture.DEPTH_UNITS)
    color = dev.add_sensor("Color")
    color_profile = color.add_video_stream(
        fixture.video_stream(rs.stream.color, rs.format.rgb8, 3, 1, fixture.DEPTH_FPS, 1.0)
    ).as_video_stream_profile()
    pose = dev.add_sensor("Pose")
    stream = rs.pose_stream()
    stream.type, stream.index, stream.uid, stream.fps, stream.fmt = (
        rs.stream.pose,
        0,
        2,
        200,
        rs.format.six_dof,
    )
    pose_profile = pose.add_pose_stream(stream).as_pose_stream_profile()
    return dev, {
        "depth": (depth, depth_profile),
        "color": (color, color_profile),
        "pose": (pose, pose_profile),
    }


def events(truth: dict, streams: dict) -> list[tuple[float, rs.software_sensor, object]]:
    """Every fixture frame as (time, sensor, software frame), in time order."""
    out = []
    depth, dp = streams["depth"]
    color, cp = streams["color"]
    pose, pp = streams["pose"]
    for k, t in enumerate(truth["depth_timestamp_ms"]):
        out.append(
            (t, 0, depth, fixture.video_frame(truth["depth"][k], dp, t, int(truth["depth_frame_number"][k])))
        )
        out.append((t, 1, color, fixture.video_frame(truth["color"][k], cp, t, k)))
    for i, t in enumerate(truth["pose_timestamp_ms"]):
        frame = fixture.pose_frame(truth["pose_translation"][i], truth["pose_rotation_xyzw"][i], pp, t, i)
        out.append((t, 2, pose, frame))
    return [(t, s, f) for t, _, s, f in sorted(out, key=lambda e: (e[0], e[1]))]


def main(out: Path, gripper: Path) -> None:
    with np.load(FIXTURE) as npz:
        truth = dict(npz)
    dev, streams = software_device()
    source = DeviceSource([dev], live=False)
    started = threading.Event()

    def inject() -> None:
        started.wait()
        last = None
        for t, sensor, frame in events(truth, streams):
            if last is not None and t - last > 1.0:  # a new depth instant: pace the feed
                time.sleep(PACE_S * (t - last) / (1000.0 / fixture.DEPTH_FPS))
            last = t
            if isinstance(frame, rs.software_pose_frame):
                sensor.on_pose_frame(frame)
            else:
                sensor.on_video_frame(frame)
        time.sleep(0.5)
        source.finished.set()

    threading.Thread(target=inject, daemon=True).start()

    def tick(stats) -> None:
        started.set()

    record(out, source, FileGripper(gripper), session_id="session", task="pick", tick=tick, tick_s=0.05)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
