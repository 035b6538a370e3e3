"""Trials at a placement: the task's placed object (``TaskSpec.region.object``) put at an absolute xy.

A ``Placement`` (``schemas.placement``) is a point ``xy`` of the base frame (m) and a half-range
``radius_m`` (x, y): a trial at it resets the scene as usual (``SimEnv.reset(seed)``: robosuite's draw
of every object, the arm's joint noise), then moves the placed object, at rest, so its xy is ``xy``
plus an offset drawn uniformly in ``[-radius_m, radius_m]`` per axis from its own generator seeded by
the trial's reset seed (``PLACEMENT_STREAM``, apart from the env's three streams): the same trial seed
gives the same offset on every arm and for every policy, and the arm's noise does not depend on it.
Its height and orientation stay as the reset drew them; parts riding on it (the drawer on its cabinet)
move with it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from schemas.placement import Placement
from umigen.sim.scene import apply_placement
from umigen.sim.sim_env import SimEnv, SimObservation
from umigen.sim.spec import PlacementRegion, task_spec

PLACEMENT_STREAM = 3
"""The stream number of a trial's placement offset (``SimEnv`` seeds streams 0-2 from the same seed)."""


def placed_xy(placement: Placement, seed: int) -> np.ndarray:
    """The placed object's xy (2,) for the trial reset with ``seed``."""
    rng = np.random.default_rng([seed, PLACEMENT_STREAM])
    return np.asarray(placement.xy) + rng.uniform(-1.0, 1.0, 2) * np.asarray(placement.radius_m)


def check_inside(task: str, points: list[tuple[float, float]]) -> PlacementRegion:
    """``task``'s region, or ValueError naming the first of ``points`` outside it."""
    region = region_of(task)
    for k, xy in enumerate(points):
        if not region.contains(xy):
            raise ValueError(
                f"point {k} ({xy[0]:g}, {xy[1]:g}) is outside {task}'s workspace "
                f"({region.object}: {region.describe()})"
            )
    return region


def region_of(task: str) -> PlacementRegion:
    """``task``'s placement region, or ValueError when the task has none."""
    region = task_spec(task).region
    if region is None:
        raise ValueError(f"task {task} has no placement region (umigen.sim.spec)")
    return region


def whole_region(task: str) -> Placement:
    """Trials placed uniformly over all of ``task``'s region."""
    region = region_of(task)
    return Placement(xy=region.centre, radius_m=region.half_range_m)


def place_at(env: SimEnv, xy: np.ndarray) -> SimObservation:
    """Move the env's placed object so its xy is ``xy`` (its height and orientation kept)."""
    region = region_of(env.task)
    poses = env.object_poses()
    dx, dy = np.asarray(xy, dtype=np.float64) - poses[region.object][:2, 3]
    return env.place(apply_placement(poses, {region.object: [dx, dy, 0.0]}, env.spec))


class PlacedEnv:
    """``env`` whose every ``reset(seed)`` puts the placed object per ``placement`` (module docstring);
    otherwise the env itself."""

    def __init__(self, env: SimEnv, placement: Placement) -> None:
        region_of(env.task)
        self.env, self.placement = env, placement
        self.horizon = env.horizon

    def reset(self, seed: int) -> SimObservation:
        self.env.reset(seed)
        return place_at(self.env, placed_xy(self.placement, seed))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)  # everything else is the env's (step, privileged, frames, ...)
