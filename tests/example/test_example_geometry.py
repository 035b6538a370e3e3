"""The example's depth, poses and calibration agree with its ground truth, independently of the
pipeline's own calibration code: recovered points lie on the true surfaces."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
from PIL import Image

from schemas.camera import Intrinsics
from umigen.example import GroundTruth, make_example_sessions
from umigen.example.rig import l515_intrinsics
from umigen.example.sensor import cast, pixel_rays_cam
from umigen.geometry import apply, compose, deproject_depth, interpolate_poses, invert, pose7_to_matrix


def _depth_m(session: Path, frame: int) -> np.ndarray:
    scale = json.loads((session / "session.json").read_text())["depth_scale"]
    units = np.asarray(Image.open(session / "depth" / f"{frame:06d}.png"))
    assert units.dtype == np.uint16
    return units.astype(np.float32) * np.float32(scale)


def _intrinsics(session: Path) -> Intrinsics:
    return Intrinsics.model_validate(json.loads((session / "session.json").read_text())["intrinsics"])


def _frames(gt: GroundTruth) -> list[int]:
    events = ("pregrasp", "close_end", "lift_end", "preplace", "open_end")
    return [0, *(gt.event_frame(e) for e in events), gt.num_frames - 1]


def test_deprojected_depth_lies_on_the_true_surfaces(example_sessions: list[Path]) -> None:
    for session in example_sessions:
        gt = GroundTruth.load(session)
        intrinsics = _intrinsics(session)
        for frame in _frames(gt):
            points_cam, _ = deproject_depth(_depth_m(session, frame), intrinsics)
            points_base = apply(gt.T_base_cam[frame], points_cam.astype(np.float64))
            query = o3d.core.Tensor(points_base.astype(np.float32))
            dist = gt.scene_at(frame).compute_distance(query).numpy()
            assert len(dist) > 0.8 * intrinsics.width * intrinsics.height
            assert np.median(dist) < 1e-3, f"{session.name} frame {frame}"
            assert np.percentile(dist, 99) < 5e-3


def test_depth_units_round_trip_to_the_true_depth(example_sessions: list[Path]) -> None:
    session = example_sessions[0]
    gt = GroundTruth.load(session)
    intrinsics = _intrinsics(session)
    rays, ray_len = pixel_rays_cam(intrinsics)
    for frame in _frames(gt):
        hits, _ = cast(gt.scene_at(frame), gt.T_base_cam[frame], rays)
        true_z = hits["t_hit"]
        measured = _depth_m(session, frame).reshape(-1)
        returned = measured > 0
        assert np.all(np.isfinite(true_z[returned]))
        assert np.median(np.abs(measured[returned] - true_z[returned])) < 1e-3
        # The L515's minimum range (less half a depth unit of rounding).
        assert np.all(measured[returned] * ray_len[returned] >= 0.25 - 2e-4)
        assert not np.any(returned[true_z * ray_len < 0.245])
        assert 0.005 < 1.0 - returned.mean() < 0.25  # some holes, mostly returns


def test_ground_truth_camera_follows_the_documented_chain(example_sessions: list[Path]) -> None:
    for session in example_sessions:
        gt = GroundTruth.load(session)
        chain = compose(gt.T_base_odom, compose(gt.T_odom_tracker, gt.T_tracker_cam))
        np.testing.assert_allclose(gt.T_base_cam, chain, atol=1e-12)
        ee = compose(gt.T_base_odom, compose(gt.T_odom_tracker, gt.T_tracker_ee))
        np.testing.assert_allclose(gt.T_base_ee, ee, atol=1e-12)
        T_ee_cam = compose(invert(gt.T_tracker_ee), gt.T_tracker_cam)
        np.testing.assert_allclose(gt.T_ee_cam, T_ee_cam, atol=1e-12)


def test_interpolated_tracker_stream_matches_the_true_poses(example_sessions: list[Path]) -> None:
    for session in example_sessions:
        gt = GroundTruth.load(session)
        poses = np.loadtxt(session / "poses.csv", delimiter=",", skiprows=1)
        T = interpolate_poses(gt.frame_timestamps_s, poses[:, 0], pose7_to_matrix(poses[:, 1:]))
        np.testing.assert_allclose(T[:, :3, 3], gt.T_odom_tracker[:, :3, 3], atol=2e-5)
        rot_err = np.linalg.norm(T[:, :3, :3] - gt.T_odom_tracker[:, :3, :3], axis=(1, 2))
        assert rot_err.max() < 1e-4
        grip = np.loadtxt(session / "gripper.csv", delimiter=",", skiprows=1)
        width = np.interp(gt.frame_timestamps_s, grip[:, 0], grip[:, 1])
        np.testing.assert_allclose(width, gt.gripper_width_m, atol=5e-4)


def _assert_objects_seen_at_first_frame(session: Path) -> None:
    gt = GroundTruth.load(session)
    points_cam, _ = deproject_depth(_depth_m(session, 0), _intrinsics(session))
    points = apply(gt.T_base_cam[0], points_cam.astype(np.float64))
    closest = gt.scene_at(0).compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))
    ids = closest["geometry_ids"].numpy()
    names = list(gt.mesh_names)
    for name, box in ((str(gt.object_name), gt.object_aabb), (str(gt.target_name), gt.target_aabb)):
        on_it = points[ids == names.index(name)]
        assert len(on_it) >= 20, f"{name} barely visible in {session}"
        inside = np.all((on_it >= box[0] - 3e-3) & (on_it <= box[1] + 3e-3), axis=1)
        assert inside.mean() > 0.95


def test_objects_are_seen_in_the_first_frame_inside_their_boxes(example_sessions: list[Path]) -> None:
    for session in example_sessions:
        _assert_objects_seen_at_first_frame(session)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_objects_are_seen_in_the_first_frame_for_other_seeds(seed: int, tmp_path: Path) -> None:
    for session in make_example_sessions(tmp_path, 3, seed=seed, width=160, height=120, fps=2.0):
        _assert_objects_seen_at_first_frame(session)


@pytest.mark.parametrize(("width", "height"), [(640, 480), (320, 240), (160, 120)])
def test_intrinsics_scale_with_the_image(width: int, height: int) -> None:
    k = l515_intrinsics(width, height)
    full = l515_intrinsics(640, 480)
    assert (full.fx, full.fy, full.cx, full.cy) == (605.2, 604.6, 318.9, 240.7)
    assert k.fx == pytest.approx(full.fx * width / 640) and k.fy == pytest.approx(full.fy * height / 480)
    assert (k.cx + 0.5) / width == pytest.approx((full.cx + 0.5) / 640)
