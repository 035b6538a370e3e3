"""Calibrating the bundled example recovers the true geometry (paper eqs. 1–3)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from umigen.calibration import IngestOptions, calibrate_session
from umigen.example import GroundTruth
from umigen.geometry import invert, pose7_to_matrix
from umigen.io.session_folder import read_session


def test_recovered_base_frame_points_lie_on_the_true_surfaces(example_session):
    gt = GroundTruth.load(example_session)
    ep = calibrate_session(read_session(example_session), options=IngestOptions(points=2048))
    medians = []
    for t in range(0, ep.length, 10):
        n = ep.point_count[t]
        pts = ep.point_cloud[t, :n, :3].astype(np.float32)
        dist = gt.scene_at(t).compute_distance(pts).numpy()
        medians.append(np.median(dist))
    assert np.median(medians) < 1e-3, medians
    assert max(medians) < 2e-3, medians


def test_recovered_end_effector_poses_match_ground_truth(example_session):
    gt = GroundTruth.load(example_session)
    ep = calibrate_session(read_session(example_session), options=IngestOptions(points=256))
    T = pose7_to_matrix(ep.ee_pose)
    err = invert(gt.T_base_ee) @ T
    assert np.linalg.norm(err[:, :3, 3], axis=1).max() < 1e-3
    assert np.degrees(Rotation.from_matrix(err[:, :3, :3]).magnitude()).max() < 0.1
    np.testing.assert_allclose(ep.gripper, gt.gripper_width_m, atol=1e-3)


def test_both_observation_frames_are_kept_and_agree_through_cam_pose(example_session):
    ep = calibrate_session(read_session(example_session), options=IngestOptions(points=256))
    t, n = 5, ep.point_count[5]
    T_base_cam = pose7_to_matrix(ep.cam_pose[t])
    back = ep.point_cloud_cam[t, :n, :3] @ T_base_cam[:3, :3].T + T_base_cam[:3, 3]
    np.testing.assert_allclose(back, ep.point_cloud[t, :n, :3], atol=1e-5)
    assert ep.agent_pos.shape == (ep.length, 10) and ep.action.shape == (ep.length, 10)
    np.testing.assert_array_equal(ep.action[:-1], ep.agent_pos[1:])
