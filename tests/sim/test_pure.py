"""Simulator-free parts of umigen.sim: placements, actions, clouds, fidelity metrics, expert stepping."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from schemas.camera import Intrinsics
from umigen.geometry.transforms import pose7_to_matrix, rot_z, translation
from umigen.sim.actions import pose_vector, to_robosuite, vector_pose
from umigen.sim.cameras import CameraFrame, check_depth, frame_points, sample_cloud, view_cloud_cam
from umigen.sim.experts.base import Expert, Phase, down_pose, grip, nearest_yaw, yaw_of
from umigen.sim.fidelity import symmetric_nn_distance, unseen_share
from umigen.sim.scene import apply_placement, poses_array, poses_from_array
from umigen.sim.sim_env import PrivilegedState
from umigen.sim.spec import ROBOTS, SPECS, TASKS, task_spec

K84 = Intrinsics(width=84, height=84, fx=54.7, fy=54.7, cx=41.5, cy=41.5)


def test_benchmark_grid() -> None:
    assert TASKS == ("Lift", "Stack", "PickPlaceCan", "NutAssemblySquare", "CloseDrawer")
    assert ROBOTS == ("Panda", "UR5e", "Kinova3", "IIWA")
    with pytest.raises(ValueError, match="unknown task"):
        task_spec("Door")
    for spec in SPECS.values():
        lo, hi = spec.workspace_array()
        assert np.all(lo < hi) and lo[2] > 0.8  # the crop starts above the table top


def test_placement_turns_about_the_object_and_carries_its_parts() -> None:
    spec = task_spec("CloseDrawer")
    cabinet = translation([0.2, 0.1, 0.8]) @ rot_z(0.1)
    drawer = cabinet @ translation([-0.1, 0.0, 0.0])
    out = apply_placement({"cabinet": cabinet, "drawer": drawer}, {"cabinet": [0.01, 0.02, 0.0, 0.5]}, spec)
    np.testing.assert_allclose(out["cabinet"][:3, 3], [0.21, 0.12, 0.8])
    np.testing.assert_allclose(out["cabinet"][:3, :3], rot_z(0.6)[:3, :3], atol=1e-12)
    # the drawer keeps its pose relative to the cabinet
    np.testing.assert_allclose(
        np.linalg.inv(out["cabinet"]) @ out["drawer"], translation([-0.1, 0, 0]), atol=1e-12
    )
    with pytest.raises(ValueError, match="moves with its parent"):
        apply_placement({"cabinet": cabinet, "drawer": drawer}, {"drawer": [0.0, 0.0, 0.0]}, spec)
    with pytest.raises(KeyError, match="no object"):
        apply_placement({"cabinet": cabinet, "drawer": drawer}, {"vase": [0.0, 0.0, 0.0]}, spec)


def test_pose_array_round_trip() -> None:
    spec = task_spec("Stack")
    poses = {"cubeA": translation([0.1, 0, 0.82]) @ rot_z(1.0), "cubeB": translation([0, 0.1, 0.83])}
    back = poses_from_array(poses_array(poses, spec), spec)
    for name in poses:
        np.testing.assert_allclose(back[name], poses[name], atol=1e-12)


def test_action_translation_to_robosuite() -> None:
    T = translation([0.1, -0.2, 1.0]) @ pose7_to_matrix(
        np.array([0, 0, 0, *Rotation.from_euler("xyz", [3.0, 0.2, -1]).as_quat()])
    )
    action = pose_vector(T, 1.0)
    assert action.shape == (10,) and action.dtype == np.float32
    np.testing.assert_allclose(vector_pose(action), T, atol=1e-6)
    rs = to_robosuite(action)
    np.testing.assert_allclose(rs[:3], T[:3, 3], atol=1e-6)
    np.testing.assert_allclose(Rotation.from_rotvec(rs[3:6]).as_matrix(), T[:3, :3], atol=1e-6)
    assert rs[6] == 1.0
    with pytest.raises(ValueError, match="finite"):
        to_robosuite(np.zeros(7))


def test_depth_sanity_check() -> None:
    good = np.linspace(0.2, 1.0, 84 * 84, dtype=np.float32).reshape(84, 84)
    check_depth(good, 0.01, 50.0, "cam")
    with pytest.raises(RuntimeError, match="NaN"):
        check_depth(np.where(good > 0.5, np.nan, good), 0.01, 50.0, "cam")
    with pytest.raises(RuntimeError, match="every depth value"):
        check_depth(np.full((84, 84), 0.3, np.float32), 0.01, 50.0, "cam")
    with pytest.raises(RuntimeError, match="leaves"):
        check_depth(good * 100, 0.01, 50.0, "cam")


def _plane_frame(depth: float) -> CameraFrame:
    """A camera 1 m above z = 0 looking straight down at a plane ``depth`` below it."""
    T_base_cam = translation([0.0, 0.0, 1.0]) @ pose7_to_matrix(np.array([0, 0, 0, 1.0, 0, 0, 0]))
    rgb = np.zeros((84, 84, 3), np.uint8)
    rgb[:, :, 0] = np.arange(84)[None, :]  # red = column index
    return CameraFrame(
        rgb=rgb, depth_m=np.full((84, 84), depth, np.float32), T_base_cam=T_base_cam, intrinsics=K84
    )


def test_frame_points_land_on_the_plane_inside_the_crop() -> None:
    frame = _plane_frame(0.6)
    workspace = np.array([[-0.1, -0.1, 0.3], [0.1, 0.1, 0.5]])
    base, cam = frame_points(frame, workspace)
    assert len(base) > 100
    np.testing.assert_allclose(base[:, 2], 0.4, atol=1e-5)
    assert np.all(np.abs(base[:, :2]) <= 0.1)
    np.testing.assert_allclose(cam[:, 2], 0.6, atol=1e-5)
    # camera x right = base x (rotated 180 deg about x): the red channel grows with base x
    assert np.corrcoef(base[:, 0], base[:, 3])[0, 1] > 0.99
    assert len(frame_points(frame, workspace + [[0, 0, 1.0], [0, 0, 1.0]])[0]) == 0


def test_sample_cloud_pads_by_repeating_real_points() -> None:
    rng = np.random.default_rng(0)
    base = np.concatenate([rng.uniform(size=(40, 3)), np.full((40, 3), 255.0)], axis=1).astype(np.float32)
    cloud = sample_cloud(base, base[:, :3] - 1.0, 64)
    assert cloud.count == 40 and cloud.base.shape == (64, 6) and cloud.cam.shape == (64, 6)
    assert len(np.unique(cloud.base, axis=0)) == 40
    np.testing.assert_allclose(cloud.cam[:, :3], cloud.base[:, :3] - 1.0)
    np.testing.assert_allclose(cloud.cam[:, 3:], cloud.base[:, 3:])
    assert sample_cloud(base, base[:, :3], 16).count == 16
    assert sample_cloud(base[:0], base[:0, :3], 8).count == 0


def test_the_camera_view_is_uncropped_random_pixels_in_the_camera_frame() -> None:
    frame = _plane_frame(0.6)
    view, count = view_cloud_cam(frame, 512, np.random.default_rng(0))
    assert view.shape == (512, 6) and count == 512 and len(np.unique(view, axis=0)) == 512
    np.testing.assert_allclose(view[:, 2], 0.6, atol=1e-6)  # camera frame: z is the depth
    # uniform over the image (no crop): the red channel (column index) spreads over every column
    assert view[:, 3].min() < 5 and view[:, 3].max() > 78 and abs(view[:, 3].mean() - 41.5) < 4
    again, _ = view_cloud_cam(frame, 512, np.random.default_rng(0))
    np.testing.assert_array_equal(again, view)  # the generator decides the pixels
    # beyond the sensor's range nothing comes back; fewer pixels than asked are all kept, then repeated
    far = CameraFrame(frame.rgb, np.full((84, 84), 9.0, np.float32), frame.T_base_cam, frame.intrinsics)
    assert view_cloud_cam(far, 64, np.random.default_rng(0))[1] == 0
    few, n = view_cloud_cam(frame, 84 * 84 + 10, np.random.default_rng(0))
    assert n == 84 * 84 and np.array_equal(few[n:], few[:10])


def test_nn_distance() -> None:
    rng = np.random.default_rng(1)
    a = rng.uniform(size=(200, 3))
    assert symmetric_nn_distance(a, a) == 0.0
    assert symmetric_nn_distance(a, a + [0, 0, 0.01]) == pytest.approx(0.01, rel=0.05)
    assert np.isnan(symmetric_nn_distance(a, a[:0]))


def test_unseen_share() -> None:
    frame = _plane_frame(0.6)
    on_plane = np.array([[0.0, 0.0, 0.4], [0.05, 0.05, 0.4]])
    behind_camera = np.array([[0.0, 0.0, 1.5]])
    outside_image = np.array([[2.0, 0.0, 0.4]])
    under_plane = np.array([[0.0, 0.0, 0.3]])  # hidden by the plane the camera sees
    pts = np.concatenate([on_plane, behind_camera, outside_image, under_plane])
    args = (frame.T_base_cam, K84, (0.01, 2.5))
    assert unseen_share(on_plane, *args, frame.depth_m) == 0.0
    assert unseen_share(pts, *args, frame.depth_m) == pytest.approx(3 / 5)
    assert unseen_share(pts, *args) == pytest.approx(2 / 5)  # without depth no occlusion test


def test_nearest_yaw_and_down_pose() -> None:
    assert nearest_yaw(0.1, 3.0, np.pi / 2) == pytest.approx(0.1 + 2 * np.pi / 2)
    T = down_pose(np.array([0.1, 0.2, 0.9]), 0.7)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1])
    assert yaw_of(T) == pytest.approx(0.7)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_expert_moves_at_bounded_speed_through_its_phases() -> None:
    goal = down_pose(np.array([0.3, 0.0, 0.9]), 0.0)
    expert = Expert([Phase("go", lambda s: goal, -1.0, speed=0.01, turn=0.05), grip("close", 1.0, steps=3)])
    ee = down_pose(np.array([0.0, 0.0, 0.9]), 0.5)
    steps, last = 0, ee[:3, 3]
    while not expert.done:
        action = expert.act(PrivilegedState(ee=ee, gripper=0.08, objects={}))
        assert np.linalg.norm(action[:3] - last) <= 0.01 + 1e-6  # float32 actions
        last = action[:3].astype(np.float64)
        ee = vector_pose(action)  # a perfect tracker
        steps += 1
    assert 30 <= steps <= 36
    np.testing.assert_allclose(ee, goal, atol=1e-6)
    assert action[9] == 1.0 and expert.phase == "done"
