"""A toy reaching task written as a Lance dataset in the DESIGN.md §6 layout, for policy tests.

A red sphere (radius 3 cm) lies at a random place on the table; the end-effector starts above it at a
random place and moves towards a point 2 cm above the sphere's centre at most 2 cm per step, then
closes the gripper. Rows: ``action`` (10,) = target ee xyz + rot6d + gripper command (-1 open, +1
close); ``agent_pos`` (10,) = ee xyz + rot6d + gripper opening (m). Clouds: ``point_cloud`` base frame,
``point_cloud_cam`` in a camera at the ee looking down (z forward = base -z), ``front_point_cloud``
the same points in the base frame; the last ``PAD`` rows of every cloud are zero padding
(``point_count``). With ``view``, the camera's own view ``wrist_view_cam`` (the sphere in the camera
frame, and ``FAR`` of its points replaced by a floor ``FAR_M`` away, beyond any policy's depth clip)
and its count ``wrist_view_count`` are stored as a simulator collection stores them (extras columns).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import lance
import numpy as np
import pyarrow as pa

from umigen.geometry import matrix_to_pose7, matrix_to_rot6d

R_BASE_CAM = np.diag([1.0, -1.0, -1.0])  # camera looking straight down
ROT6D = matrix_to_rot6d(R_BASE_CAM).astype(np.float32)
STEP_M = 0.02
CLOSE_M = 0.03
OPEN_M = 0.08
RADIUS_M = 0.03
PAD = 8
FAR, FAR_M = 16, 3.0


@dataclass
class ToyState:
    target: np.ndarray  # (3,) sphere centre, base frame
    ee: np.ndarray  # (3,) end-effector position, base frame
    gripper: float  # opening in metres


def reset(rng: np.random.Generator) -> ToyState:
    target = np.array([rng.uniform(0.3, 0.6), rng.uniform(-0.2, 0.2), 0.05])
    ee = np.array([rng.uniform(0.3, 0.6), rng.uniform(-0.2, 0.2), rng.uniform(0.25, 0.35)])
    return ToyState(target, ee, OPEN_M)


def expert_action(s: ToyState) -> np.ndarray:
    goal = s.target + np.array([0.0, 0.0, 0.02])
    delta = goal - s.ee
    dist = float(np.linalg.norm(delta))
    xyz = s.ee + delta * min(1.0, STEP_M / max(dist, 1e-9))
    grip = 1.0 if dist < CLOSE_M else -1.0
    return np.concatenate([xyz, ROT6D, [grip]]).astype(np.float32)


def apply(s: ToyState, action: np.ndarray) -> ToyState:
    delta = np.asarray(action[:3], dtype=np.float64) - s.ee
    dist = float(np.linalg.norm(delta))
    ee = s.ee + delta * min(1.0, STEP_M / max(dist, 1e-9))
    return ToyState(s.target, ee, 0.0 if action[9] > 0 else OPEN_M)


def success(s: ToyState) -> bool:
    return s.gripper == 0.0 and float(np.linalg.norm(s.ee - s.target)) < CLOSE_M + 0.01


def agent_pos(s: ToyState) -> np.ndarray:
    return np.concatenate([s.ee, ROT6D, [s.gripper]]).astype(np.float32)


def clouds(s: ToyState, points: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, 6) base-frame, camera-frame and camera-view clouds of the sphere, last PAD rows zero
    padding (module docstring)."""
    real = points - PAD
    d = rng.normal(size=(real, 3))
    xyz = s.target + RADIUS_M * d / np.linalg.norm(d, axis=1, keepdims=True)
    rgb = np.tile([255.0, 0.0, 0.0], (real, 1))
    base = np.zeros((points, 6), np.float32)
    cam = np.zeros((points, 6), np.float32)
    base[:real] = np.hstack([xyz, rgb])
    cam[:real] = np.hstack([(xyz - s.ee) @ R_BASE_CAM, rgb])
    view = cam.copy()
    view[real - FAR : real, :3] = np.hstack([rng.uniform(-1.0, 1.0, size=(FAR, 2)), np.full((FAR, 1), FAR_M)])
    return base, cam, view


def _pose7(xyz: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R_BASE_CAM, xyz
    return matrix_to_pose7(T).astype(np.float32)


def episode_rows(name: str, length: int, points: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    s = reset(rng)
    rows = []
    for t in range(length):
        base, cam, view = clouds(s, points, rng)
        action = expert_action(s)
        rows.append(
            {
                "wrist_view_cam": view.ravel(),
                "wrist_view_count": np.array([points - PAD], np.int32),
                "episode_id": name,
                "frame": t,
                "point_cloud": base.ravel(),
                "point_cloud_cam": cam.ravel(),
                "front_point_cloud": base.ravel(),
                "agent_pos": agent_pos(s),
                "action": action,
                "ee_pose": _pose7(s.ee),
                "cam_pose": _pose7(s.ee),
                "gripper": np.float32(s.gripper),
                "point_count": np.int32(points - PAD),
            }
        )
        s = apply(s, action)
    return rows


def _table(rows: list[dict], points: int, view: bool) -> pa.Table:
    cloud = pa.list_(pa.float32(), points * 6)
    pose = pa.list_(pa.float32(), 7)
    extras = [("wrist_view_cam", cloud), ("wrist_view_count", pa.list_(pa.int32(), 1))] if view else []
    schema = pa.schema(
        [
            *extras,
            ("episode_id", pa.string()),
            ("frame", pa.int32()),
            ("point_cloud", cloud),
            ("point_cloud_cam", cloud),
            ("front_point_cloud", cloud),
            ("agent_pos", pa.list_(pa.float32())),
            ("action", pa.list_(pa.float32())),
            ("ee_pose", pose),
            ("cam_pose", pose),
            ("gripper", pa.float32()),
            ("point_count", pa.int32()),
        ]
    )
    return pa.Table.from_pylist([{k: r[k] for k in schema.names} for r in rows], schema=schema)


def write_toy_dataset(
    root: Path | str,
    episodes: int = 6,
    length: int = 24,
    points: int = 96,
    seed: int = 0,
    tag: str = "v1",
    storage_options: dict[str, str] | None = None,
    view: bool = True,
) -> str:
    """Write ``root/frames.lance`` (rows shuffled) and ``root/episodes.lance`` (a folder or an
    object-store URI); version 1 of both is tagged ``tag``; then one more episode is appended to the
    frames as version 2. Returns the dataset URI."""
    uri = str(root).rstrip("/")
    rng = np.random.default_rng(seed)
    rows = [r for e in range(episodes) for r in episode_rows(f"ep{e:03d}", length + e % 3, points, seed + e)]
    order = rng.permutation(len(rows))
    write = functools.partial(lance.write_dataset, storage_options=storage_options)
    frames = write(_table([rows[i] for i in order], points, view), f"{uri}/frames.lance")
    frames.tags.create(tag, 1)
    extra = episode_rows(f"ep{episodes:03d}", length, points, seed + episodes)
    write(_table(extra, points, view), f"{uri}/frames.lance", mode="append")
    names = [f"ep{e:03d}" for e in range(episodes + 1)]
    meta = pa.table({"episode_id": names, "task": ["toy_reach"] * len(names)})
    write(meta, f"{uri}/episodes.lance").tags.create(tag, 1)  # as storage tags both tables
    return uri
