"""Trials at a placement (``umigen.sim.placement``): the placed object lands within the radius of its
point, at an offset drawn from the trial's seed alone; the arm's joint noise is the plain reset's."""

from __future__ import annotations

import numpy as np

from schemas.placement import Placement
from umigen.sim.parallel import run_jobs

POINT, RADIUS = (0.1, -0.1), (0.015, 0.015)


def placed_scenes(task: str, robot: str, seeds: list[int]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per seed: the placed object's xy after a placed reset, and the arm's joints after a placed and
    a plain reset."""
    from umigen.sim.placement import PlacedEnv, region_of
    from umigen.sim.sim_env import SimEnv

    name = region_of(task).object
    with SimEnv(task, robot, views=()) as env:
        placed = PlacedEnv(env, Placement(xy=POINT, radius_m=RADIUS))
        out = []
        for seed in seeds:
            placed.reset(seed)
            xy, joints = env.object_poses()[name][:2, 3].copy(), env.joint_positions()
            env.reset(seed)
            out.append((xy, joints, env.joint_positions()))
        return out


def test_a_placed_reset_puts_the_object_near_its_point_and_leaves_the_arm_alone() -> None:
    seeds = [0, 1, 2, 3]
    lift, drawer, lift_ur5e = run_jobs(
        placed_scenes, [("Lift", "Panda", seeds), ("CloseDrawer", "Panda", seeds), ("Lift", "UR5e", seeds)], 2
    )
    for scenes in (lift, drawer, lift_ur5e):
        xy = np.array([s[0] for s in scenes])
        assert np.all(np.abs(xy - POINT) <= np.array(RADIUS) + 1e-6)
        assert len({tuple(np.round(p, 6)) for p in xy}) == len(seeds)  # a fresh offset per trial seed
        for _, placed_joints, plain_joints in scenes:
            np.testing.assert_array_equal(placed_joints, plain_joints)
    # the same trial seed puts the cube at the same spot on every arm
    np.testing.assert_allclose([s[0] for s in lift], [s[0] for s in lift_ur5e], atol=1e-9)
