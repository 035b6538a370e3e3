"""The written example sessions follow the session-folder contract (DESIGN.md §4.1)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from schemas.calibration import Calibration
from schemas.session import SessionManifest
from umigen.example import GROUND_TRUTH_FILE, GroundTruth, make_example_sessions
from umigen.example.rig import DEPTH_SCALE_M, l515_intrinsics


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=np.float64)


def test_folder_holds_the_documented_files(example_sessions: list[Path]) -> None:
    assert [p.name for p in example_sessions] == ["demo_0", "demo_1"]
    assert sorted(p.name for p in example_sessions[0].parent.iterdir()) == ["demo_0", "demo_1"]
    for session in example_sessions:
        names = {p.name for p in session.iterdir()}
        expected = {"session.json", "calibration.yaml", "frames.csv", "depth", "color", "poses.csv"}
        assert names == expected | {"gripper.csv", GROUND_TRUTH_FILE}


def test_manifest_and_calibration_validate(example_sessions: list[Path]) -> None:
    for i, session in enumerate(example_sessions):
        manifest = SessionManifest.model_validate(json.loads((session / "session.json").read_text()))
        assert manifest.session_id == f"umigen-example-seed0-demo{i}"
        assert manifest.intrinsics == l515_intrinsics(160, 120)
        assert manifest.depth_scale == DEPTH_SCALE_M == 0.00025
        calib = Calibration.model_validate(yaml.safe_load((session / "calibration.yaml").read_text()))
        gt = GroundTruth.load(session)
        np.testing.assert_array_equal(calib.T_tracker_cam.as_array(), gt.T_tracker_cam)
        np.testing.assert_array_equal(calib.T_base_odom.as_array(), gt.T_base_odom)
        np.testing.assert_array_equal(calib.T_tracker_ee.as_array(), gt.T_tracker_ee)
        assert calib.depth_range_m == (0.25, 1.0)


def test_streams_have_the_documented_columns_and_rates(example_sessions: list[Path]) -> None:
    for session in example_sessions:
        gt = GroundTruth.load(session)
        header, frames = _read_csv(session / "frames.csv")
        assert header == ["frame", "timestamp_s"]
        np.testing.assert_array_equal(frames[:, 0], np.arange(len(frames)))
        np.testing.assert_array_equal(frames[:, 1], gt.frame_timestamps_s)
        assert 60 <= len(frames) <= 130
        np.testing.assert_allclose(np.diff(frames[:, 1]), 1 / 30.0, atol=1e-6)

        header, poses = _read_csv(session / "poses.csv")
        assert header == ["timestamp_s", "tx", "ty", "tz", "qx", "qy", "qz", "qw"]
        np.testing.assert_allclose(np.diff(poses[:, 0]), 1 / 200.0, atol=1e-9)
        assert poses[0, 0] <= frames[0, 1] - 0.05 and poses[-1, 0] >= frames[-1, 1] + 0.05
        np.testing.assert_allclose(np.linalg.norm(poses[:, 4:], axis=1), 1.0, atol=1e-8)
        np.testing.assert_allclose(poses[0, 1:4], 0.0, atol=1e-12)  # the odometry origin is the start

        header, grip = _read_csv(session / "gripper.csv")
        assert header == ["timestamp_s", "width_m"]
        np.testing.assert_allclose(np.diff(grip[:, 0]), 1 / 50.0, atol=1e-9)
        assert grip[0, 1] == grip[-1, 1] == 0.085 and grip[:, 1].min() < 0.05


def test_images_match_frames_and_intrinsics(example_sessions: list[Path]) -> None:
    session = example_sessions[0]
    n = len(GroundTruth.load(session).frame_timestamps_s)
    depth_files = sorted((session / "depth").iterdir())
    assert [p.name for p in depth_files] == [f"{i:06d}.png" for i in range(n)]
    assert sorted(p.name for p in (session / "color").iterdir()) == [p.name for p in depth_files]
    depth = Image.open(depth_files[0])
    color = Image.open(session / "color" / depth_files[0].name)
    assert depth.mode == "I;16" and depth.size == (160, 120)
    assert color.mode == "RGB" and color.size == (160, 120)


def test_rewriting_replaces_the_folder_and_leaves_no_temporaries(tmp_path: Path) -> None:
    (tmp_path / "demo_0").mkdir()
    (tmp_path / "demo_0" / "stale.txt").write_text("old")
    paths = make_example_sessions(tmp_path, 1, width=32, height=24, fps=5.0)
    assert paths == [tmp_path / "demo_0"]
    assert [p.name for p in tmp_path.iterdir()] == ["demo_0"]
    assert not (tmp_path / "demo_0" / "stale.txt").exists()
