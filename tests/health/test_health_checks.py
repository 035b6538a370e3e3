"""``umigen check``'s health report: each fault planted in a copy of an example session is flagged by its
own check, and only that one; the clean session and the bundled example pass."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from schemas.health import HealthThresholds
from tests.health import faults
from umigen.example import make_example_sessions
from umigen.geometry import invert
from umigen.health import check_session
from umigen.health.gripper import tcp_disc
from umigen.io.session_folder import read_session


def failed(session: Path) -> dict[str, float]:
    return {c.name: c.value for c in check_session(read_session(session)).failures()}


@pytest.fixture
def copy(small_session, tmp_path):
    return faults.copy_session(small_session, tmp_path / "s")


@pytest.mark.parametrize("which", ["small_session", "example_session"])
def test_the_clean_session_passes_every_check(which, request):
    report = check_session(read_session(request.getfixturevalue(which)))
    assert report.passed, report.to_markdown()
    ran = {c.name for c in report.checks if c.passed is not None}
    assert ran == {
        "dropped frames", "duplicated frames", "pose jumps", "pose gaps", "time offset", "drift",
        "gripper depth holes",
    }  # fmt: skip
    assert abs(report.measurements["time_offset_ms"]) < 2.0 and report.measurements["drift_mm"] < 1.0


def test_a_tracking_jump_is_flagged(copy):
    faults.tracking_jump(copy, at_s=2.0, jump_m=0.02)
    assert failed(copy) == {"pose jumps": pytest.approx(20.0, abs=0.5)}


def test_a_centimetre_of_drift_is_flagged(copy):
    faults.drift(copy, total_m=0.01)
    found = failed(copy)
    assert list(found) == ["drift"] and 8.0 < found["drift"] < 11.0


def test_a_40ms_stream_offset_is_flagged_and_measured(copy):
    faults.stream_offset(copy, 0.040)
    assert failed(copy) == {"time offset": pytest.approx(-40.0, abs=2.0)}


def test_five_dropped_frames_are_flagged_and_counted(copy):
    faults.drop_frames(copy, [30, 31, 32, 70, 71])
    assert failed(copy) == {"dropped frames": 5}


def test_a_repeated_image_is_a_duplicated_frame(copy):
    shutil.copy(copy / "depth" / "000040.png", copy / "depth" / "000041.png")
    assert failed(copy) == {"duplicated frames": 1}


def test_low_tracker_confidence_is_flagged(copy):
    faults.confidence(copy, low_from_s=1.0, low_to_s=1.2)
    report = check_session(read_session(copy))
    assert [c.name for c in report.failures()] == ["tracker confidence"]
    faults.confidence(copy, low_from_s=0.0, low_to_s=0.0)
    assert check_session(read_session(copy)).passed


def test_depth_holes_around_the_gripper_are_flagged(copy):
    rec = read_session(copy)
    cal = rec.calibration
    p_cam = (invert(cal.T_tracker_cam.as_array()) @ cal.T_tracker_ee.as_array())[:3, 3]
    disc = tcp_disc(rec.manifest.intrinsics, p_cam, HealthThresholds().gripper_radius_m)
    for i in range(rec.num_frames):
        depth = np.array(Image.open(rec.depth_path(i)))
        depth[disc] = 0
        Image.fromarray(depth).save(rec.depth_path(i))
    assert failed(copy) == {"gripper depth holes": pytest.approx(1.0)}


def test_checks_needing_the_device_geometry_do_not_run_without_a_calibration(copy):
    (copy / "calibration.yaml").unlink()
    report = check_session(read_session(copy))
    assert report.passed
    assert {c.name for c in report.checks if c.passed is None} >= {
        "time offset",
        "drift",
        "gripper depth holes",
    }


def test_the_summary_names_each_failure(copy):
    faults.stream_offset(copy, 0.040)
    report = check_session(read_session(copy))
    page = report.to_markdown()
    assert page.startswith(f"# Session health: {report.session_id} — FAIL")
    assert "| time offset | -40" in page and "**FAIL**" in page
    assert report.reasons().startswith("time offset: poses at t -40")


@pytest.mark.slow
def test_the_bundled_example_passes(tmp_path):
    for session in make_example_sessions(tmp_path):  # 3 demos at 640 × 480, as `umigen pipeline` makes
        report = check_session(read_session(session))
        assert report.passed, report.to_markdown()
