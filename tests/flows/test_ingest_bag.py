"""``umigen ingest recording.bag --gripper FILE [--trim]``: a bag is a session."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from storage import read_episodes

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "realsense"
IDENTITY = np.eye(4).tolist()


def umigen(*args: str, api: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PREFECT_API_URL": api}
    return subprocess.run(
        [sys.executable, "-m", "flows.cli", *args],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture
def bag(tmp_path) -> tuple[Path, np.ndarray]:
    """The fixture recording copied, a calibration, and its depth timestamps (s)."""
    path = tmp_path / "take1.bag"
    shutil.copy(FIXTURES / "session.bag", path)
    cal = {
        "T_tracker_cam": IDENTITY,
        "T_base_odom": IDENTITY,
        "T_tracker_ee": IDENTITY,
        "depth_range_m": [0.1, 5.0],
    }
    (tmp_path / "calibration.yaml").write_text(yaml.safe_dump(cal))
    with np.load(FIXTURES / "session.npz") as truth:
        return path, truth["depth_timestamp_ms"] / 1000.0


def write_gripper(path: Path, start_s: float, end_s: float) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["timestamp_s", "width_m"])
        for t in np.linspace(start_s, end_s, 50):
            w.writerow([f"{t:.6f}", "0.08"])
    return path


def ingest(bag: Path, *extra: str, api: str) -> subprocess.CompletedProcess:
    cal = bag.parent / "calibration.yaml"
    out = bag.parent / "ds"
    return umigen(
        "ingest",
        str(bag),
        "--out",
        str(out),
        "--calibration",
        str(cal),
        "--points",
        "256",
        "--no-events",
        "--allow-unhealthy",  # the fixture's poses do not follow its depth (health: time offset, drift)
        *extra,
        api=api,
    )


def test_a_bag_with_a_gripper_log_is_ingested_as_a_session(bag, prefect_api):
    path, depth_s = bag
    gripper = write_gripper(path.parent / "gripper.csv", depth_s[0] - 1, depth_s[-1] + 1)
    r = ingest(path, "--gripper", str(gripper), api=prefect_api)
    assert r.returncode == 0, r.stderr
    assert "ingested although its health failed" in r.stdout + r.stderr
    (episode,) = read_episodes(str(path.parent / "ds"))
    assert episode.length == len(depth_s) and episode.meta.episode_id == "take1"
    session = path.parent / "take1.session"
    assert (session / "gripper.csv").read_bytes() == gripper.read_bytes()
    again = ingest(path, "--gripper", str(gripper), api=prefect_api)  # the session folder is reused
    assert again.returncode == 0 and "(0 written)" in again.stdout


def test_trim_keeps_the_frames_the_gripper_log_covers(bag, prefect_api):
    path, depth_s = bag
    gripper = write_gripper(path.parent / "gripper.csv", depth_s[5] - 1e-4, depth_s[14] + 1e-4)
    refused = ingest(path, "--gripper", str(gripper), api=prefect_api)
    assert refused.returncode == 2
    assert f"error: {path}: poses: 10 of {len(depth_s)} depth frames lie outside" in refused.stderr
    assert "pass --trim" in refused.stderr and not (path.parent / "take1.session").exists()
    assert sorted(p.name for p in path.parent.iterdir()) == ["calibration.yaml", "gripper.csv", "take1.bag"]
    r = ingest(path, "--gripper", str(gripper), "--trim", api=prefect_api)
    assert r.returncode == 0, r.stderr
    assert "ingested although its health failed" in r.stdout + r.stderr
    (episode,) = read_episodes(str(path.parent / "ds"))
    assert episode.length == 10
    np.testing.assert_allclose(episode.timestamp_s, depth_s[5:15], atol=1e-6)


def test_a_bag_needs_its_gripper_log(bag, prefect_api):
    path, _ = bag
    r = ingest(path, api=prefect_api)
    assert r.returncode == 2 and r.stderr.startswith(
        f"error: {path}: --gripper: a bag carries no gripper signal"
    )
