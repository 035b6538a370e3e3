"""What each benchmark task is, as one record (``TaskSpec``) per task in ``SPECS``: horizon, workspace
crop, scene objects, the robosuite environment class, the scripted expert, where the arms stand, and
how its demos become a generation spec; and the cameras used.

Pure data, no robosuite import: classes and functions are named by import path (``"module:name"``,
resolved by ``resolve`` when used). All coordinates are in the ``base`` frame of the dataset, which is
the robosuite world frame (z up, table top at z = 0.8 m), shared by every arm. A task is added by one
record in ``SPECS`` (or ``register_task`` from elsewhere; docs/extending.md).

A *scene object* is a body whose pose the benchmark records (``Episode.extras["object_poses"]``, one
(K, 7) xyz + qxyzw row block per frame, in ``TaskSpec.objects`` order) and can re-place for replay:

- ``free``:  a loose object on a free joint (set through ``qpos``)
- ``fixed``: a static body (moved by editing ``model.body_pos`` / ``body_quat``)
- ``slide``: the moving part of an articulation (its pose follows from its joint; recorded, not placed)
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

ROBOTS: tuple[str, ...] = ("Panda", "UR5e", "Kinova3", "IIWA")
"""Arms of the benchmark; all carry the same gripper, so the wrist view is the same on each."""

GRIPPER = "PandaGripper"
WRIST_CAMERA = "robot0_eye_in_hand"
FRONT_CAMERA = "agentview"
CONTROL_FREQ_HZ = 20
DEPTH_RANGE_M = (0.01, 2.5)
"""Depth kept when turning a depth image into points (beyond: sky / walls)."""

ObjectKind = Literal["free", "fixed", "slide"]


@dataclass(frozen=True)
class SceneObject:
    """A body the benchmark records: ``name`` (placement key), MuJoCo ``body`` and ``joint`` names, and
    for a ``slide`` part the ``parent`` object it rides on. ``success_pos_attr``: for a ``fixed`` body
    whose position the task's success test reads from an attribute of the environment (PickPlaceCan's
    ``bin2_pos``), that attribute, kept with the body when it is placed (such a body cannot turn: the
    test is axis-aligned)."""

    name: str
    body: str
    kind: ObjectKind
    joint: str | None = None
    parent: str | None = None
    success_pos_attr: str | None = None


@dataclass(frozen=True)
class Generation:
    """How a task's simulated demos become a generation spec (``umigen.sim.generation_specs``): a
    placement moves object ``placed`` by uniform x, y offsets within ``±reach_m``; ``parts`` names the
    function ``(Episode) -> (objects, stages)`` that annotates a source episode from its privileged
    state."""

    placed: str
    reach_m: float
    parts: str


@dataclass(frozen=True)
class PlacementRegion:
    """Where the spatial-generalisation experiment places a task's ``object`` (its xy in the base frame,
    m): the box from ``xy_min`` to ``xy_max``, much wider than robosuite's own placement range, where
    the scripted expert still succeeds (measured: docs/experiments.md)."""

    object: str
    xy_min: tuple[float, float]
    xy_max: tuple[float, float]

    @property
    def centre(self) -> tuple[float, float]:
        return ((self.xy_min[0] + self.xy_max[0]) / 2, (self.xy_min[1] + self.xy_max[1]) / 2)

    @property
    def half_range_m(self) -> tuple[float, float]:
        return ((self.xy_max[0] - self.xy_min[0]) / 2, (self.xy_max[1] - self.xy_min[1]) / 2)

    def contains(self, xy: tuple[float, float] | list[float], tol: float = 1e-9) -> bool:
        return all(lo - tol <= v <= hi + tol for v, lo, hi in zip(xy, self.xy_min, self.xy_max, strict=True))

    def describe(self) -> str:
        (x0, y0), (x1, y1) = self.xy_min, self.xy_max
        return f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}] m"


@dataclass(frozen=True)
class TaskSpec:
    """One task: episode ``horizon`` (control steps), crop box ``workspace`` ((2, 3) min/max corners, base
    frame) and the recorded ``objects`` (the first is the manipulated one); ``env_class`` names its
    robosuite environment class, ``expert`` its scripted expert ``(robot) -> Expert``; ``base_xpos`` is
    where every arm's base stands (world frame) where it differs from robosuite's spot; ``generation``
    how its demos are generated from (None: not generated from); ``region``, for the tasks of the
    spatial experiment, where its placed object may be put anywhere."""

    name: str
    horizon: int
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]]
    objects: tuple[SceneObject, ...]
    env_class: str
    expert: str
    base_xpos: tuple[float, float, float] | None = None
    generation: Generation | None = None
    region: PlacementRegion | None = None

    def workspace_array(self) -> np.ndarray:
        """The crop box as a (2, 3) float64 array of min and max corners."""
        return np.asarray(self.workspace, dtype=np.float64)

    def object(self, name: str) -> SceneObject:
        for obj in self.objects:
            if obj.name == name:
                return obj
        known = ", ".join(o.name for o in self.objects)
        raise KeyError(f"task {self.name} has no object {name!r} (known: {known})")


def resolve(path: str) -> Any:
    """The object an import path ``"module:name"`` names (imported now)."""
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


# Crop just above the table top (z = 0.8) so the table itself is left out; the box is large enough that
# the gripper, which every wrist frame sees, stays inside it throughout the tasks.
_TABLE_BOX = ((-0.45, -0.45, 0.805), (0.45, 0.45, 1.5))

SPECS: dict[str, TaskSpec] = {
    "Lift": TaskSpec(
        "Lift",
        horizon=150,
        workspace=_TABLE_BOX,
        objects=(SceneObject("cube", "cube_main", "free", "cube_joint0"),),
        env_class="robosuite.environments.manipulation.lift:Lift",
        expert="umigen.sim.experts.lift:lift_expert",
        generation=Generation("cube", 0.05, "umigen.sim.generation_specs:lift_parts"),
        region=PlacementRegion("cube", (-0.12, -0.12), (0.12, 0.12)),
    ),
    "Stack": TaskSpec(
        "Stack",
        horizon=250,
        workspace=_TABLE_BOX,
        objects=(
            SceneObject("cubeA", "cubeA_main", "free", "cubeA_joint0"),
            SceneObject("cubeB", "cubeB_main", "free", "cubeB_joint0"),
        ),
        env_class="robosuite.environments.manipulation.stack:Stack",
        expert="umigen.sim.experts.stack:stack_expert",
    ),
    "PickPlaceCan": TaskSpec(
        "PickPlaceCan",
        horizon=300,
        # bin floors' top is at z = 0.82
        workspace=((-0.2, -0.6, 0.825), (0.4, 0.65, 1.5)),
        objects=(
            SceneObject("can", "Can_main", "free", "Can_joint0"),
            SceneObject("bin", "bin2", "fixed", success_pos_attr="bin2_pos"),
        ),
        env_class="robosuite.environments.manipulation.pick_place:PickPlaceCan",
        expert="umigen.sim.experts.can:can_expert",
        base_xpos=(-0.4, -0.1, 0.0),  # robosuite: (-0.5, -0.1, 0)
        generation=Generation("can", 0.03, "umigen.sim.generation_specs:can_parts"),
        region=PlacementRegion("can", (-0.01, -0.41), (0.21, -0.09)),
    ),
    "NutAssemblySquare": TaskSpec(
        "NutAssemblySquare",
        horizon=400,
        workspace=_TABLE_BOX,
        objects=(
            SceneObject("nut", "SquareNut_main", "free", "SquareNut_joint0"),
            SceneObject("peg", "peg1", "fixed"),
        ),
        env_class="robosuite.environments.manipulation.nut_assembly:NutAssemblySquare",
        expert="umigen.sim.experts.square:square_expert",
        base_xpos=(-0.51, 0.0, 0.0),  # robosuite: (-0.56, 0, 0)
    ),
    "CloseDrawer": TaskSpec(
        "CloseDrawer",
        horizon=150,
        workspace=_TABLE_BOX,
        objects=(
            SceneObject("drawer", "cabinet_drawer", "slide", "cabinet_slide", parent="cabinet"),
            SceneObject("cabinet", "cabinet_main", "fixed"),
        ),
        env_class="umigen.sim.drawer:CloseDrawer",
        expert="umigen.sim.experts.drawer:drawer_expert",
        region=PlacementRegion("cabinet", (0.15, -0.12), (0.27, 0.12)),
    ),
}
"""Every task by name: the benchmark's five, and any added by ``register_task``."""

TASKS: tuple[str, ...] = tuple(SPECS)
"""The benchmark's tasks."""


def task_spec(task: str) -> TaskSpec:
    """The spec of ``task``, or ValueError naming the known tasks."""
    if task not in SPECS:
        raise ValueError(f"unknown task {task!r}; known: {', '.join(SPECS)}")
    return SPECS[task]


def register_task(spec: TaskSpec) -> TaskSpec:
    """Add ``spec`` to ``SPECS`` under its name (a name already taken by another record is an error)."""
    if SPECS.get(spec.name, spec) != spec:
        raise ValueError(f"task {spec.name!r} is already registered with another record")
    SPECS[spec.name] = spec
    return spec


def generated_tasks() -> tuple[str, ...]:
    """The tasks whose demos are generated from (their record has a ``generation``)."""
    return tuple(name for name, spec in SPECS.items() if spec.generation is not None)


def check_robot(robot: str) -> str:
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; known: {', '.join(ROBOTS)}")
    return robot
