"""``umigen record``: a session folder from RealSense devices (``umigen.io.realsense_record``)."""

from __future__ import annotations

import contextlib
import re
import shutil
import time
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path

from schemas.errors import InputError
from umigen.io.gripper_sources import Mapping, gripper_source
from umigen.io.realsense_devices import connected_devices, sdk_version
from umigen.io.realsense_record import DeviceSource, RecorderStats, live_source, playback_source, record
from umigen.io.session_folder import read_calibration


def device_report() -> list[str]:
    """What is connected and whether the installed librealsense drives it, one line each."""
    lines = [f"librealsense (pyrealsense2) {'.'.join(map(str, sdk_version()))}"]
    devices = connected_devices()
    for d in devices:
        state = "ok" if d.drivable else f"NOT usable: {d.reason}"
        lines.append(f"{d.name} {d.serial} [{d.product_line}]: {state}".replace("  ", " "))
    if not devices:
        lines.append("no RealSense device seen (USB or SDK)")
    return lines


@contextlib.contextmanager
def _source(bag: Path | None) -> Iterator[DeviceSource]:
    if bag is None:
        yield live_source()
    else:
        with playback_source(bag) as source:
            yield source


def _stop_rule(duration_s: float | None, max_frames: int | None) -> Callable[[RecorderStats], str | None]:
    start = time.monotonic()

    def stop(stats: RecorderStats) -> str | None:
        if duration_s is not None and time.monotonic() - start >= duration_s:
            return f"duration {duration_s:g} s"
        if max_frames is not None and stats.written >= max_frames:
            return f"{max_frames} frames"
        return None

    return stop


def record_session(
    out: Path,
    *,
    bag: Path | None = None,
    gripper: str = "keyboard",
    gripper_map: str | None = None,
    poses: Path | None = None,
    calibration: Path | None = None,
    session_id: str | None = None,
    task: str = "unknown",
    duration_s: float | None = None,
    max_frames: int | None = None,
    size: tuple[int, int] | None = None,
    fps: int | None = None,
    tick: Callable[[RecorderStats], None] = lambda stats: None,
) -> Path:
    """Record from the connected devices (or ``bag`` played back) into ``out``; with ``calibration`` the
    file is copied into the session (checked first)."""
    if calibration is not None:
        read_calibration(calibration)
    if poses is not None and not poses.is_file():
        raise InputError(poses, "<file>", "missing")
    sid = (
        session_id
        or re.sub(r"[^A-Za-z0-9._-]", "_", out.name)
        or datetime.now(UTC).strftime("session-%Y%m%d-%H%M%S")
    )
    source_gripper = gripper_source(gripper, Mapping.parse(gripper_map))
    with _source(bag) as source:
        session = record(
            out,
            source,
            source_gripper,
            session_id=sid,
            task=task,
            poses=poses,
            size=size,
            fps=fps,
            stop=_stop_rule(duration_s, max_frames),
            tick=tick,
        )
    if calibration is not None:
        shutil.copyfile(calibration, session / "calibration.yaml")
    return session
