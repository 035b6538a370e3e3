"""Every task × arm builds, renders sane depth each step, and sees its objects where they are.

Each environment lives in its own spawned process (one rendering environment per process).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.sim import jobs
from umigen.sim import ROBOTS, TASKS
from umigen.sim.parallel import run_jobs

PAIRS = [(t, r) for t in TASKS for r in ROBOTS]


@pytest.fixture(scope="module")
def probes() -> dict:
    return dict(zip(PAIRS, run_jobs(jobs.probe_env, PAIRS, workers=2), strict=True))


@pytest.mark.parametrize(("task", "robot"), PAIRS)
def test_clouds_are_consistent_and_see_the_object(probes: dict, task: str, robot: str) -> None:
    p = probes[(task, robot)]
    obs = p["obs"]
    for cloud in (obs.wrist_cloud, obs.wrist_cloud_cam, obs.front_cloud):
        assert cloud.shape == (256, 6) and cloud.dtype == np.float32 and np.all(np.isfinite(cloud))
    # the wrist view is full; the 84x84 front view may have fewer points above the table than asked for
    assert obs.wrist_count == 256 and 50 <= obs.front_count <= 256
    assert obs.agent_pos.shape == (10,) and obs.agent_pos.dtype == np.float32
    assert 0.0 <= obs.gripper <= 0.085 and obs.agent_pos[9] == pytest.approx(obs.gripper)
    # the camera-frame cloud is the base-frame cloud seen from the wrist camera's pose
    assert p["cloud_cam_error"] < 1e-4
    assert p["cam_pose_error"] < 1e-5 and p["ee_pose_error"] < 1e-5
    # the fingers are always in the wrist view, a few cm in front of the lens
    assert np.any(obs.wrist_cloud_cam[:, 2] < 0.1)
    # a camera sees the manipulated object's top where the simulator says it is (the front camera faces
    # the arm, so it sees the drawer's handle from behind the cabinet: for CloseDrawer the wrist does)
    assert min(p["nearest"].values()) < 0.02, p["nearest"]
    if task != "CloseDrawer":
        assert p["nearest"]["front"] < 0.02, p["nearest"]


def test_wrist_camera_sits_alike_on_every_arm(probes: dict) -> None:
    reference = probes[("Lift", "Panda")]["T_ee_cam"]
    # OpenCV camera: looks along the ee's z (towards the fingers), 9.7 cm behind the fingertips
    np.testing.assert_allclose(reference[:3, 3], [0.0, 0.05, -0.097], atol=1e-6)
    np.testing.assert_allclose(reference[:3, 2], [0.0, 0.0, 1.0], atol=1e-6)
    for p in probes.values():
        np.testing.assert_allclose(p["T_ee_cam"], reference, atol=1e-6)


def test_cameras_do_not_change_the_physics() -> None:
    (with_cameras, without) = run_jobs(
        jobs.trajectories_with_and_without_cameras, [("Stack", "UR5e", 20)], 1
    )[0]
    np.testing.assert_array_equal(with_cameras, without)
    assert np.linalg.norm(with_cameras[-1] - with_cameras[0]) > 0.03  # it did move


@pytest.mark.parametrize("task", ["Lift", "CloseDrawer"])  # a free object; a fixed body and its drawer
def test_a_seed_sets_the_same_scene_on_every_arm(task: str) -> None:
    seeds = [0, 1, 2]
    per_arm = dict(
        zip(ROBOTS, run_jobs(jobs.reset_scenes, [(task, r, seeds) for r in ROBOTS], 2), strict=True)
    )
    for robot, resets in per_arm.items():
        for seed, (poses, _), (reference, _) in zip(seeds, resets, per_arm["Panda"], strict=True):
            for name in reference:
                np.testing.assert_allclose(poses[name], reference[name], atol=1e-9, err_msg=f"{robot} {seed}")
    panda = per_arm["Panda"]
    assert not np.allclose(panda[0][0][task_object(task)], panda[1][0][task_object(task)])  # seeds differ
    joints = [q for _, q in panda]
    assert not np.allclose(joints[0], joints[1])  # and the arm's joint noise is drawn too


def task_object(task: str) -> str:
    return {"Lift": "cube", "CloseDrawer": "cabinet"}[task]


def test_only_one_rendering_env_per_process() -> None:
    (message,) = run_jobs(jobs.second_render_env_refused, [("Lift", "Panda")], 1)
    assert "already lives" in message


@pytest.mark.parametrize(
    ("task", "placement"),
    [
        ("CloseDrawer", {"cabinet": [0.02, -0.01, 0.0, 0.1]}),  # a fixed body carrying a slide part
        ("Stack", {"cubeA": [0.03, 0.0, 0.0, 0.5], "cubeB": [-0.02, 0.02, 0.0]}),  # free bodies
        ("NutAssemblySquare", {"peg": [0.0, 0.02, 0.0, 0.2]}),  # a fixed arena body
    ],
)
def test_placement_puts_objects_where_asked(task: str, placement: dict) -> None:
    ((before, wanted, after),) = run_jobs(jobs.placed_scene, [(task, "Panda", placement)], 1)
    for name in wanted:
        np.testing.assert_allclose(after[name], wanted[name], atol=1e-6, err_msg=name)
    moved = [n for n in wanted if not np.allclose(wanted[n], before[n])]
    assert set(moved) >= set(placement)
