"""Privileged scene state: the poses ``T_base_obj`` of a task's scene objects, read from and written to
the simulator, and placements applied to them.

A placement maps an object name to ``[dx, dy, dz]`` or ``[dx, dy, dz, yaw]``: the object is turned by
``yaw`` about the vertical axis through its own origin, then shifted by ``(dx, dy, dz)`` (base frame):
``T_new = translation(p + d) @ rot_z(yaw) @ [R, 0]`` for ``T_old = [R, p]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from umigen.generation.variants import object_motion
from umigen.geometry.transforms import matrix_to_pose7, pose7_to_matrix
from umigen.sim.spec import TaskSpec


def _wxyz_to_matrix(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return pose7_to_matrix(np.array([*pos, x, y, z, w]))


def _matrix_to_pos_wxyz(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pose = matrix_to_pose7(T)
    return pose[:3], np.array([pose[6], pose[3], pose[4], pose[5]])


def read_poses(sim: Any, spec: TaskSpec) -> dict[str, np.ndarray]:
    """``T_base_obj`` (4, 4) of every scene object of ``spec``, by name."""
    poses = {}
    for obj in spec.objects:
        body = sim.model.body_name2id(obj.body)
        poses[obj.name] = _wxyz_to_matrix(sim.data.body_xpos[body], sim.data.body_xquat[body])
    return poses


def poses_array(poses: dict[str, np.ndarray], spec: TaskSpec) -> np.ndarray:
    """``(K, 7)`` xyz + qxyzw of the scene objects, in ``spec.objects`` order."""
    return np.stack([matrix_to_pose7(poses[obj.name]) for obj in spec.objects])


def poses_from_array(array: np.ndarray, spec: TaskSpec) -> dict[str, np.ndarray]:
    """Inverse of ``poses_array``: ``(K, 7)`` to name -> ``T_base_obj`` (4, 4)."""
    array = np.asarray(array, dtype=np.float64)
    if array.shape != (len(spec.objects), 7):
        raise ValueError(f"{spec.name} object poses must be ({len(spec.objects)}, 7), got {array.shape}")
    return {obj.name: pose7_to_matrix(row) for obj, row in zip(spec.objects, array, strict=True)}


def apply_placement(
    poses: dict[str, np.ndarray], placement: dict[str, list[float]] | None, spec: TaskSpec
) -> dict[str, np.ndarray]:
    """The poses after ``placement`` (see the module docstring); objects it leaves out stay put.

    A ``slide`` object (an articulated part) cannot be placed on its own: it moves with its parent.
    """
    out = {name: T.copy() for name, T in poses.items()}
    for name, offset in (placement or {}).items():
        obj = spec.object(name)
        if obj.kind == "slide":
            raise ValueError(f"{spec.name}: {name!r} moves with its parent; place the parent instead")
        if len(offset) not in (3, 4):
            raise ValueError(f"placement of {name!r} must be [dx, dy, dz] or [dx, dy, dz, yaw], got {offset}")
        yaw = float(offset[3]) if len(offset) == 4 else 0.0
        # generation's object motion about the object's own vertical axis; parts riding on it follow
        dx, dy, dz = (float(v) for v in offset[:3])
        motion = object_motion((dx, dy, dz, yaw), out[name][:3, 3])
        out[name] = motion @ out[name]
        for part in spec.objects:
            if part.kind == "slide" and part.parent == name:
                out[part.name] = motion @ out[part.name]
    return out


def write_poses(env: Any, spec: TaskSpec, poses: dict[str, np.ndarray]) -> None:
    """Put the scene objects at ``poses`` (name -> ``T_base_obj``, any subset), at rest, and run forward.

    ``free`` objects are set through their joint, ``fixed`` bodies through the model (``body_pos`` /
    ``body_quat``), a ``slide`` part through its joint position along the slide axis.
    """
    sim = env.sim
    for obj in spec.objects:
        if obj.name not in poses or obj.kind != "fixed":
            continue
        pos, quat = _matrix_to_pos_wxyz(poses[obj.name])
        body = sim.model.body_name2id(obj.body)
        sim.model.body_pos[body] = pos
        sim.model.body_quat[body] = quat
        if obj.success_pos_attr is not None:
            if not np.allclose(poses[obj.name][:3, :3], np.eye(3), atol=1e-6):
                raise ValueError(
                    f"{spec.name}'s {obj.name} cannot turn: robosuite's success test is axis-aligned"
                )
            setattr(env, obj.success_pos_attr, pos.copy())  # the task's success test reads it from here
    sim.forward()
    for obj in spec.objects:
        if obj.name not in poses:
            continue
        if obj.kind == "free":
            pos, quat = _matrix_to_pos_wxyz(poses[obj.name])
            sim.data.set_joint_qpos(obj.joint, np.concatenate([pos, quat]))
            sim.data.set_joint_qvel(obj.joint, np.zeros(6))
        elif obj.kind == "slide":
            assert obj.joint is not None, f"{spec.name}: the slide part {obj.name} names its joint"
            _set_slide(sim, obj.joint, poses[obj.name])
    sim.forward()


def _set_slide(sim: Any, joint: str, T_base_part: np.ndarray) -> None:
    """Set a slide joint so its child body lands as near ``T_base_part`` as the joint allows."""
    jid = sim.model.joint_name2id(joint)
    addr = sim.model.get_joint_qpos_addr(joint)
    body = sim.model.jnt_bodyid[jid]
    sim.data.qpos[addr] = 0.0
    sim.data.qvel[sim.model.get_joint_qvel_addr(joint)] = 0.0
    sim.forward()
    axis_world = sim.data.xmat[body].reshape(3, 3) @ sim.model.jnt_axis[jid]
    travel = float(np.dot(T_base_part[:3, 3] - sim.data.xpos[body], axis_world))
    low, high = sim.model.jnt_range[jid]
    sim.data.qpos[addr] = np.clip(travel, low, high)


class FixedBodies:
    """The model-level poses of a task's ``fixed`` bodies as built (and the environment attributes that
    follow them, ``SceneObject.success_pos_attr``), to restore before every reset (a reset restores the
    state, not the model, so a placed fixed body would otherwise stay moved)."""

    def __init__(self, env: Any, spec: TaskSpec) -> None:
        model = env.sim.model
        self._bodies = [model.body_name2id(o.body) for o in spec.objects if o.kind == "fixed"]
        self._pos = {b: model.body_pos[b].copy() for b in self._bodies}
        self._quat = {b: model.body_quat[b].copy() for b in self._bodies}
        attrs = [o.success_pos_attr for o in spec.objects if o.kind == "fixed" and o.success_pos_attr]
        self._attrs = {attr: np.array(getattr(env, attr)) for attr in attrs}

    def restore(self, env: Any) -> None:
        for b in self._bodies:
            env.sim.model.body_pos[b] = self._pos[b]
            env.sim.model.body_quat[b] = self._quat[b]
        for attr, pos in self._attrs.items():
            setattr(env, attr, pos.copy())
