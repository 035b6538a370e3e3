"""``check_session``: every health check of one session, in one pass over its depth frames."""

from __future__ import annotations

import hashlib

import numpy as np

from schemas.calibration import Calibration
from schemas.health import HealthCheck, HealthReport, HealthThresholds
from umigen.geometry import invert
from umigen.health.gripper import hole_fraction, tcp_disc
from umigen.health.plane import Plane, fit_plane
from umigen.health.streams import frame_timing, pose_gaps, pose_jumps, tracker_confidence
from umigen.health.table import fit_table
from umigen.io.session_folder import SessionRecording


def _frames_pass(
    rec: SessionRecording, cal: Calibration | None, limits: HealthThresholds
) -> tuple[int, list[Plane | None], list[float]]:
    """Read every depth frame once: how many repeat their predecessor's image, each frame's table plane
    and its hole fraction around the TCP (empty without a calibration)."""
    equal, planes, holes = 0, [], []
    previous = None
    disc = None
    if cal is not None:
        T_cam_ee = invert(cal.T_tracker_cam.as_array()) @ cal.T_tracker_ee.as_array()
        disc = tcp_disc(rec.manifest.intrinsics, T_cam_ee[:3, 3], limits.gripper_radius_m)
    near_far = cal.depth_range_m if cal is not None else (0.1, 2.0)
    for i in range(rec.num_frames):
        depth = rec.depth_m(i)
        digest = hashlib.blake2b(depth.tobytes(), digest_size=16).digest()
        equal += digest == previous
        previous = digest
        if cal is not None:
            planes.append(fit_plane(depth, rec.manifest.intrinsics, near_far, seed=i))
            if disc is not None:
                holes.append(hole_fraction(depth, disc))
    return equal, planes, holes


def _not_run(name: str, why: str) -> HealthCheck:
    return HealthCheck(name=name, passed=None, detail=why)


def _table_checks(
    rec: SessionRecording, cal: Calibration, planes: list[Plane | None], limits: HealthThresholds
) -> tuple[list[HealthCheck], dict[str, float]]:
    fit = fit_table(
        rec.frame_timestamps_s,
        planes,
        rec.pose_timestamps_s,
        rec.T_odom_tracker,
        cal.T_tracker_cam.as_array(),
        limits.search_offset_ms / 1000.0,
    )
    seen = sum(p is not None for p in planes)
    if fit is None:
        why = f"the table plane was found in {seen} of {len(planes)} frames, too few"
        return [_not_run("time offset", why), _not_run("drift", why)], {}
    offset_ms = fit.offset_s * 1000.0
    checks = [
        HealthCheck(
            name="time offset",
            passed=bool(abs(offset_ms) <= limits.max_time_offset_ms),
            value=offset_ms,
            threshold=limits.max_time_offset_ms,
            unit="ms",
            detail=f"poses at t {offset_ms:+.1f} ms match depth at t best ({fit.frames} frames)",
        ),
        HealthCheck(
            name="drift",
            passed=bool(fit.drift_mm <= limits.max_drift_mm and fit.tilt_deg <= limits.max_tilt_deg),
            value=fit.drift_mm,
            threshold=limits.max_drift_mm,
            unit="mm",
            detail=f"table plane in odom: offset range {fit.drift_mm:.1f} mm, tilt {fit.tilt_deg:.2f}° "
            f"(≤ {limits.max_tilt_deg:g}°)",
        ),
    ]
    return checks, {"time_offset_ms": offset_ms, "drift_mm": fit.drift_mm, "tilt_deg": fit.tilt_deg}


def _gripper_check(holes: list[float], limits: HealthThresholds) -> HealthCheck:
    if not holes:
        return _not_run("gripper depth holes", "the TCP does not image inside the depth frame")
    median = float(np.median(holes))
    return HealthCheck(
        name="gripper depth holes",
        passed=bool(median <= limits.max_gripper_hole_fraction),
        value=median,
        threshold=limits.max_gripper_hole_fraction,
        unit="of pixels",
        detail=f"median over frames within {limits.gripper_radius_m * 100:g} cm of the TCP; "
        f"worst {max(holes):.2f}",
    )


def check_session(
    rec: SessionRecording, calibration: Calibration | None = None, limits: HealthThresholds | None = None
) -> HealthReport:
    """The health report of ``rec``; ``calibration`` (default: the session's own) enables the checks that
    need the device's geometry (drift, time offset, gripper holes)."""
    limits = limits or HealthThresholds()
    cal = calibration or rec.calibration
    equal, planes, holes = _frames_pass(rec, cal, limits)
    dropped, duplicated = frame_timing(rec.frame_timestamps_s, equal, limits)
    checks = [
        dropped,
        duplicated,
        tracker_confidence(rec.confidence, limits),
        pose_jumps(rec.pose_timestamps_s, rec.T_odom_tracker, limits),
        pose_gaps(rec.pose_timestamps_s, limits),
    ]
    measurements: dict[str, float] = {}
    if cal is None:
        why = "no calibration"
        checks += [_not_run("time offset", why), _not_run("drift", why), _not_run("gripper depth holes", why)]
    else:
        table, measurements = _table_checks(rec, cal, planes, limits)
        checks += [*table, _gripper_check(holes, limits)]
    notes = [rec.cut_short] if rec.cut_short else []
    t = rec.frame_timestamps_s
    return HealthReport(
        session=str(rec.root),
        session_id=rec.manifest.session_id,
        frames=rec.num_frames,
        duration_s=float(t[-1] - t[0]) if len(t) else 0.0,
        checks=checks,
        notes=notes,
        measurements=measurements,
    )
