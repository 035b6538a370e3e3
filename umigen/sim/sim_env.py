"""``SimEnv``: one benchmark task × arm in robosuite, observed as point clouds, driven by 10-D actions.

Frames: every pose and point is in the ``base`` frame = robosuite's world frame (shared by all arms);
``T_a_b`` maps points in ``b`` to ``a``. Per step the observation holds the wrist cloud (base and camera
frame), the front cloud (base frame), ``agent_pos`` (ee xyz + rot6d + gripper opening), ``T_base_ee`` as
xyz + qxyzw and the gripper opening (m).

One ``SimEnv`` with cameras per process (see ``umigen.sim.robosuite_env``). The model is always built
with seed 0, so every process sees the same scene geometry (robosuite draws e.g. Lift's cube size when
it builds);
``seed`` seeds the resets. A reset draws from three separate streams, each seeded from the reset's seed:
the scene (object placement, the drawer's opening), the arm's joint noise, and the pixels of the camera's
view (``SimObservation.wrist_view_cam``). So a seed gives the same scene on every arm, although arms draw
different amounts of joint noise (the UR5e has six joints, the others seven).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry.transforms import invert, matrix_to_pose7
from umigen.sim.actions import pose_vector, to_robosuite
from umigen.sim.cameras import (
    CameraFrame,
    Cloud,
    camera_intrinsics,
    camera_pose,
    render,
    view_cloud,
    view_cloud_cam,
)
from umigen.sim.scene import FixedBodies, read_poses, write_poses
from umigen.sim.spec import FRONT_CAMERA, WRIST_CAMERA, task_spec

VIEWS = ("wrist", "front")
_CAMERAS = {"wrist": WRIST_CAMERA, "front": FRONT_CAMERA}


@dataclass(frozen=True)
class SimObservation:
    """What the policy sees at one step (clouds are None for views the env does not render).

    - ``wrist_cloud`` (N, 6) float32: wrist-camera points, xyz base frame + rgb 0–255
    - ``wrist_cloud_cam`` (N, 6) float32: the same points in the wrist camera's OpenCV frame
    - ``wrist_view_cam`` (N, 6) float32: the wrist camera's own view, camera frame, no workspace crop
      (``umigen.sim.cameras.view_cloud_cam``)
    - ``front_cloud`` (N, 6) float32: front-camera points, base frame
    - ``wrist_count``, ``wrist_view_count``, ``front_count``: distinct points in each cloud (the rest
      repeat them)
    - ``agent_pos`` (10,) float32: ee xyz + rot6d of ``R_base_ee`` + gripper opening (m)
    - ``ee_pose`` (7,) float32: ``T_base_ee`` as xyz + qxyzw; ``cam_pose`` (7,): ``T_base_cam`` (wrist)
    - ``gripper``: opening between the fingers (m)
    """

    wrist_cloud: np.ndarray | None
    wrist_cloud_cam: np.ndarray | None
    front_cloud: np.ndarray | None
    agent_pos: np.ndarray
    ee_pose: np.ndarray
    cam_pose: np.ndarray
    gripper: float
    wrist_count: int = 0
    front_count: int = 0
    wrist_view_cam: np.ndarray | None = None
    wrist_view_count: int = 0


@dataclass(frozen=True)
class PrivilegedState:
    """Ground truth for scripted experts: ``ee`` = ``T_base_ee`` (4, 4), ``gripper`` opening (m),
    ``objects``: name -> ``T_base_obj`` (4, 4) of the task's scene objects."""

    ee: np.ndarray
    gripper: float
    objects: dict[str, np.ndarray]


class SimEnv:
    """A benchmark environment: ``reset`` then ``step`` 10-D absolute actions for up to ``horizon`` steps.

    Args:
        task, robot: one of ``TASKS`` / ``ROBOTS``.
        points: points per cloud (farthest point sampling).
        camera_size: square image size of both cameras (pixels).
        seed: seeds the generators of resets (each reset continues them unless given its own seed).
        views: which clouds to render, a subset of ``("wrist", "front")``; none renders nothing (fast
            expert rollouts).
    """

    def __init__(
        self,
        task: str,
        robot: str,
        *,
        points: int = 512,
        camera_size: int = 84,
        seed: int = 0,
        views: Sequence[str] = VIEWS,
    ) -> None:
        from umigen.sim.robosuite_env import make_env

        unknown = set(views) - set(VIEWS)
        if unknown:
            raise ValueError(f"unknown views {sorted(unknown)}; known: {VIEWS}")
        self.task, self.robot = task, robot
        self.spec = task_spec(task)
        self.horizon = self.spec.horizon
        self.points, self.camera_size, self.views = points, camera_size, tuple(views)
        self._workspace = self.spec.workspace_array()
        # robosuite's environment (an untyped library: Any); None once closed
        self._env: Any = make_env(task, robot, seed=0, render=bool(self.views), buffer_px=camera_size)
        self._fixed = FixedBodies(self._env, self.spec)
        robot_ = self._env.robots[0]
        self._eef_site = robot_.eef_site_id["right"]
        self._finger_qpos = np.asarray(robot_._ref_gripper_joint_pos_indexes["right"])
        self._joint_qpos = np.asarray(robot_._ref_joint_pos_indexes)
        self._scene_rng, self._view_rng = np.random.default_rng(), np.random.default_rng()
        for sampler in _samplers(self._env.placement_initializer):
            sampler.rng = self._scene_rng  # robosuite gave them the env's generator, the arm's too
        self._seed(seed)
        self.frames: dict[str, CameraFrame] = {}
        """The last rendered view of each camera, by view name."""

    # --- episode control -------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> SimObservation:
        """Start an episode: fresh object placement and arm pose; ``seed`` reseeds the generator first."""
        if seed is not None:
            self._seed(seed)
        self._fixed.restore(self._env)
        self._env.reset()
        return self.observe()

    def _seed(self, seed: int) -> None:
        """Seed the scene, arm and view streams (module docstring) from ``seed``, independently."""
        for stream, rng in enumerate((self._scene_rng, self._env.rng, self._view_rng)):
            rng.bit_generator.state = np.random.default_rng([seed, stream]).bit_generator.state

    def step(self, action: np.ndarray) -> tuple[SimObservation, bool]:
        """Apply a ``(10,)`` action (absolute target xyz + rot6d in the base frame, gripper -1 open / +1
        close) for one control step; returns the new observation and whether the task is solved now."""
        self._env.step(to_robosuite(action))
        return self.observe(), self.success()

    def close(self) -> None:
        from umigen.sim.robosuite_env import close_env

        if self._env is not None:
            close_env(self._env)
            self._env = None

    def __enter__(self) -> SimEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- state -----------------------------------------------------------------------------------

    def success(self) -> bool:
        return bool(self._env._check_success())

    def ee_pose(self) -> np.ndarray:
        """``T_base_ee`` (4, 4): the gripper's ``grip_site`` between the fingertips."""
        data = self._env.sim.data
        T = np.eye(4)
        T[:3, :3] = data.site_xmat[self._eef_site].reshape(3, 3)
        T[:3, 3] = data.site_xpos[self._eef_site]
        return T

    def gripper_opening(self) -> float:
        """Distance the two fingers stand apart (m): ``q1 - q2`` of the finger slide joints."""
        q = self._env.sim.data.qpos[self._finger_qpos]
        return float(q[0] - q[1])

    def privileged(self) -> PrivilegedState:
        return PrivilegedState(
            ee=self.ee_pose(), gripper=self.gripper_opening(), objects=read_poses(self._env.sim, self.spec)
        )

    def object_poses(self) -> dict[str, np.ndarray]:
        """name -> ``T_base_obj`` (4, 4) of the task's scene objects (``spec.objects``)."""
        return read_poses(self._env.sim, self.spec)

    def joint_positions(self) -> np.ndarray:
        """The arm's joint angles (dof,) (rad)."""
        return self._env.sim.data.qpos[self._joint_qpos].copy()

    def set_joint_positions(self, q: np.ndarray) -> SimObservation:
        """Put the arm at joint angles ``q`` (dof,), at rest; returns the new observation."""
        sim = self._env.sim
        sim.data.qpos[self._joint_qpos] = q
        sim.data.qvel[self._env.robots[0]._ref_joint_vel_indexes] = 0.0
        sim.forward()
        return self.observe()

    def place(self, poses: dict[str, np.ndarray]) -> SimObservation:
        """Put scene objects at ``poses`` (name -> ``T_base_obj``), at rest; returns the new observation."""
        write_poses(self._env, self.spec, poses)
        return self.observe()

    def wrist_intrinsics(self) -> Intrinsics:
        return camera_intrinsics(self._env.sim, WRIST_CAMERA, self.camera_size)

    def T_ee_cam(self) -> np.ndarray:
        """``T_ee_cam`` (4, 4): the wrist camera (OpenCV frame) in the ee frame; the same on every arm."""
        return invert(self.ee_pose()) @ camera_pose(self._env.sim, WRIST_CAMERA)

    def observe(self) -> SimObservation:
        """Render the enabled views and read the arm's state."""
        clouds: dict[str, Cloud] = {}
        for view in self.views:
            frame = render(self._env.sim, _CAMERAS[view], self.camera_size)
            self.frames[view] = frame
            clouds[view] = view_cloud(frame, self._workspace, self.points)
        wrist_view, wrist_view_count = (
            view_cloud_cam(self.frames["wrist"], self.points, self._view_rng)
            if "wrist" in self.views
            else (None, 0)
        )
        T_base_ee = self.ee_pose()
        opening = self.gripper_opening()
        wrist, front = clouds.get("wrist"), clouds.get("front")
        return SimObservation(
            wrist_cloud=None if wrist is None else wrist.base,
            wrist_cloud_cam=None if wrist is None else wrist.cam,
            front_cloud=None if front is None else front.base,
            agent_pos=pose_vector(T_base_ee, opening),
            ee_pose=matrix_to_pose7(T_base_ee).astype(np.float32),
            cam_pose=matrix_to_pose7(camera_pose(self._env.sim, WRIST_CAMERA)).astype(np.float32),
            gripper=opening,
            wrist_count=0 if wrist is None else wrist.count,
            front_count=0 if front is None else front.count,
            wrist_view_cam=wrist_view,
            wrist_view_count=wrist_view_count,
        )


def _samplers(sampler: Any) -> list[Any]:
    """A robosuite placement sampler and every sampler it is composed of (none for ``None``)."""
    if sampler is None:
        return []
    parts = getattr(sampler, "samplers", {})
    return [sampler, *(s for part in parts.values() for s in _samplers(part))]
