"""Scripted experts succeed, and their demonstrations replay; heavier sweeps are marked slow."""

from __future__ import annotations

import numpy as np
import pytest

from tests.sim import jobs
from umigen.geometry.rotations import matrix_to_rot6d
from umigen.geometry.transforms import apply, invert, pose7_to_matrix
from umigen.sim import ROBOTS, TASKS, expert_successes
from umigen.sim.parallel import run_jobs


def test_lift_expert_succeeds_on_every_arm() -> None:
    outcomes = run_jobs(jobs.expert_lift, [(r, 3) for r in ROBOTS], workers=2)
    assert all(all(o) for o in outcomes), dict(zip(ROBOTS, outcomes, strict=True))


@pytest.fixture(scope="module")
def lift_demo() -> dict:
    return run_jobs(jobs.collect_and_replay_lift, [("Kinova3",)], 1)[0]


def test_demonstration_follows_the_dataset_contract(lift_demo: dict) -> None:
    e = lift_demo["episode"]
    T, N = e.length, e.num_points
    assert N == 512 and 40 < T < 150
    assert e.meta.episode_id == "sim-Lift-Kinova3-s0-0" and e.meta.success
    assert (e.meta.task, e.meta.embodiment, e.meta.source) == ("Lift", "Kinova3", "robosuite")
    assert e.meta.intrinsics.width == 84 and e.meta.intrinsics.cx == 41.5
    assert e.extras["front_point_cloud"].shape == (T, N, 6)
    assert e.extras["object_poses"].shape == (T, 1, 7) and e.extras["joint_pos"].shape == (T, 7)
    T_base_ee = pose7_to_matrix(e.ee_pose.astype(np.float64))
    T_base_cam = pose7_to_matrix(e.cam_pose.astype(np.float64))
    # cam_pose = ee_pose @ T_ee_cam, and the camera-frame cloud is the base cloud in that camera
    np.testing.assert_allclose(T_base_ee @ e.meta.T_ee_cam.as_array(), T_base_cam, atol=1e-4)
    cam = apply(invert(T_base_cam), e.point_cloud[..., :3].astype(np.float64))
    np.testing.assert_allclose(cam, e.point_cloud_cam[..., :3], atol=2e-4)
    # the camera's own view: camera frame, not cropped to the workspace, so it holds the table top too
    view = e.extras["wrist_view_cam"]
    assert view.shape == (T, N, 6) and np.all(e.extras["wrist_view_count"] == N)
    view_base_z = apply(T_base_cam[0], view[0, :, :3].astype(np.float64))[:, 2]
    assert np.mean(view_base_z < 0.805) > 0.3 and np.all(view[..., 2] > 0)
    # agent_pos = ee xyz + rot6d + opening; the gripper closes (action +1) and the cube rises
    np.testing.assert_allclose(e.agent_pos[:, :3], e.ee_pose[:, :3])
    np.testing.assert_allclose(e.agent_pos[:, 3:9], matrix_to_rot6d(T_base_ee[:, :3, :3]), atol=1e-5)
    np.testing.assert_allclose(e.agent_pos[:, 9], e.gripper)
    assert e.action[0, 9] == -1.0 and e.action[-1, 9] == 1.0
    cube_z = e.extras["object_poses"][:, 0, 2]
    assert cube_z[-1] - cube_z[0] > 0.04


def test_replay_reproduces_the_demonstration_and_its_view(lift_demo: dict) -> None:
    itself, moved, stale = lift_demo["results"]
    assert itself.success
    assert np.nanmax(itself.nn_distance_m) < 0.003 and np.nanmax(itself.unseen_share) < 0.01
    # the whole demonstration shifted with the cube: still succeeds, and the shifted cloud matches
    assert moved.success
    assert np.nanmedian(moved.nn_distance_m) < 0.005
    # the cube moved 9 cm, the actions not: the grasp misses
    assert not stale.success


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_every_expert_succeeds_on_every_arm(task: str) -> None:
    outcomes = run_jobs(expert_successes, [(task, r, 10) for r in ROBOTS], workers=2)
    rates = {r: float(np.mean(o)) for r, o in zip(ROBOTS, outcomes, strict=True)}
    assert min(rates.values()) >= 0.9, rates


@pytest.mark.slow
def test_every_task_replays_its_demonstration_and_a_shifted_copy() -> None:
    jobs_ = [(task, "Panda", (0.02, -0.015, 0.0)) for task in TASKS]
    for task, (itself, moved) in zip(TASKS, run_jobs(jobs.collect_and_replay_shifted, jobs_, 2), strict=True):
        assert itself.success and moved.success, task
        # a replay is not bit-exact, and two farthest-point samplings of nearly the same cloud differ
        assert np.nanmedian(itself.nn_distance_m) < 0.002 and np.nanmax(itself.nn_distance_m) < 0.006, task
        if task != "PickPlaceCan":  # there the start bin, which the wrist camera sees, stays put
            assert np.nanmedian(moved.nn_distance_m) < 0.005, task


def test_a_generated_can_demo_replays_and_vao_shows_what_the_camera_sees() -> None:
    """PickPlaceCan, can moved 3 cm: the wrist camera first sees the can during the approach (not at
    frame 0), the carry to the unmoved bin is replanned, and VAO drops what the camera could not see."""
    placement = {"can": [0.03, -0.02, 0.0]}
    ((off, on),) = run_jobs(jobs.generate_and_replay, [("PickPlaceCan", "Panda", placement)], workers=1)
    assert off.success and on.success
    assert np.nanmean(on.unseen_share) < 0.75 * np.nanmean(off.unseen_share)
    assert np.nanmean(on.nn_distance_m) < np.nanmean(off.nn_distance_m)
