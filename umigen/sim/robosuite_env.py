"""Build a robosuite 1.5 environment for one task × arm of the benchmark.

Every arm carries ``PandaGripper`` (so the wrist camera, which robosuite mounts on the arm's hand at the
same place for each arm, sees the same view) and is driven by ``OSC_POSE`` with ABSOLUTE targets in the
WORLD frame (``input_type: absolute``, ``input_ref_frame: world``): the arm part of robosuite's action is
``[x, y, z, rotvec]`` of the target ``T_base_ee`` (``ee`` = the gripper's ``grip_site``, between the
fingertips), followed by the gripper command (-1 open, +1 close). The world frame is used rather than
each arm's base because IIWA's base frame turns with its first joint. In PickPlaceCan and
NutAssemblySquare the arms stand nearer the task than robosuite puts them (their record's
``base_xpos``); objects and their placement ranges are robosuite's.

Rendering: multisampling, shadows and reflections are switched off before the render context is made
(several times faster on a CPU renderer, depth unchanged: docs/performance.md). Only ONE rendering
environment may live in a process at a time: a render context freed while another lives can corrupt the
other's depth images.

This module imports robosuite lazily (inside functions).
"""

from __future__ import annotations

import functools
import os
from typing import TYPE_CHECKING, Any

import numpy as np

from umigen.sim.spec import CONTROL_FREQ_HZ, GRIPPER, TaskSpec, check_robot, resolve, task_spec

_live_render_envs = 0


def controller_config(robot: str) -> dict[str, Any]:
    """robosuite's BASIC composite controller for ``robot`` with its arm set to absolute world targets."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo's first import: render on the CPU via EGL
    from robosuite.controllers import load_composite_controller_config

    config = load_composite_controller_config(controller="BASIC", robot=robot)
    if config is None:
        raise RuntimeError(f"robosuite has no BASIC controller for {robot}")
    arm = config["body_parts"]["right"]
    if arm["type"] != "OSC_POSE":
        raise RuntimeError(f"expected an OSC_POSE arm controller for {robot}, got {arm['type']}")
    arm["input_type"] = "absolute"
    arm["input_ref_frame"] = "world"
    return config


if TYPE_CHECKING:  # the mixins below go in front of a robosuite task class (``_env_class``)
    from robosuite.environments.manipulation.manipulation_env import ManipulationEnv as _TaskEnv
else:
    _TaskEnv = object


class _LeanRender(_TaskEnv):
    """Mixin for robosuite environments: strips render effects that cost time but leave depth alone."""

    def __init__(self, *args: Any, buffer_px: int = 84, **kwargs: Any) -> None:
        self._buffer_px = buffer_px
        super().__init__(*args, **kwargs)

    def _initialize_sim(self, xml_string: str | None = None) -> None:
        super()._initialize_sim(xml_string)
        assert self.sim is not None  # just made by robosuite's _initialize_sim
        model = self.sim.model._model
        model.vis.quality.offsamples = 0
        model.light_castshadow[:] = 0
        model.mat_reflectance[:] = 0
        model.vis.global_.offwidth = self._buffer_px
        model.vis.global_.offheight = self._buffer_px


class _NearerBase(_TaskEnv):
    """Mixin for tasks with a ``base_xpos``: every arm's base stands there, nearer the task than robosuite
    puts it. With the Panda gripper (shorter than most arms' default grippers) the Kinova3 cannot reach
    PickPlaceCan's target compartment, nor the Panda and IIWA NutAssemblySquare's peg, from robosuite's
    spot (their elbows straighten 1-4 cm short). Square moves only 5 cm: nearer still, the IIWA's elbow
    hits its joint limit over the nut."""

    base_xpos: tuple[float, float, float]

    def _load_model(self) -> None:
        super()._load_model()
        robot_model = self.robots[0].robot_model
        robot_model.set_base_xpos(np.array(self.base_xpos))


@functools.cache
def _env_class(spec: TaskSpec) -> type:
    """The robosuite class of ``spec``'s task with the lean-render mixin (and the base's spot) in front."""
    base = resolve(spec.env_class)
    if spec.base_xpos is None:
        return type(f"Umigen{spec.name}", (_LeanRender, base), {})
    return type(f"Umigen{spec.name}", (_LeanRender, _NearerBase, base), {"base_xpos": spec.base_xpos})


def make_env(task: str, robot: str, *, seed: int = 0, render: bool = True, buffer_px: int = 84) -> Any:
    """A robosuite environment of ``task`` on ``robot``.

    Args:
        task, robot: one of ``spec.TASKS`` and ``spec.ROBOTS``.
        seed: seeds robosuite's generator (object placement, joint noise at reset).
        render: give it an offscreen render context (cameras are rendered on demand, not as observations).
        buffer_px: offscreen buffer size in pixels (the largest image that will be rendered).

    The episode horizon is managed by the caller (``ignore_done``); ``hard_reset`` is off, so a reset
    never recreates the render context.
    """
    global _live_render_envs
    os.environ.setdefault("MUJOCO_GL", "egl")
    spec = task_spec(task)
    check_robot(robot)
    if render and _live_render_envs:
        raise RuntimeError("a rendering environment already lives in this process; close it first")
    env = _env_class(spec)(
        buffer_px=buffer_px,
        robots=robot,
        gripper_types=GRIPPER,
        controller_configs=controller_config(robot),
        initialization_noise="default",
        has_renderer=False,
        has_offscreen_renderer=render,
        use_camera_obs=False,
        use_object_obs=False,
        control_freq=CONTROL_FREQ_HZ,
        horizon=10_000,
        ignore_done=True,
        hard_reset=False,
        seed=seed,
    )
    if render:
        _live_render_envs += 1
    return env


def close_env(env: Any) -> None:
    """Close an environment made by ``make_env`` (and free its render context)."""
    global _live_render_envs
    if env.has_offscreen_renderer:
        _live_render_envs -= 1
    env.close()
