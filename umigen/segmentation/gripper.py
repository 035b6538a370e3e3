"""The gripper's own points in a wrist camera's view: what stays fixed in the camera frame while the
camera moves through the scene.

A wrist camera rides on the end-effector, so the gripper's points keep their camera-frame position at
every frame, while the scene's sweep across the view as the camera moves. Over a run of frames in which
the gripper keeps one state (open, or closed) and the camera travels, a camera-frame voxel occupied in
almost every frame is the gripper's (or, while closed, what it holds: it is carried, and moves with the
robot too). The box is the bounds of those voxels' points over every such run, with a margin.
"""

from __future__ import annotations

import numpy as np

from schemas.annotation import Box
from schemas.arrays import FloatArray, IntArray
from umigen.segmentation.auto import closed_frames

VOXEL_M = 0.01
PERSISTENT_SHARE = 0.8
MIN_TRAVEL_M = 0.05
MIN_FRAMES = 5
MARGIN_M = 0.005


def gripper_runs(gripper: FloatArray | None, length: int) -> list[IntArray]:
    """Frame index arrays over which the gripper keeps one state (closed, open); one run of every frame
    when there is no signal or it never changes."""
    if gripper is None:
        return [np.arange(length)]
    try:
        closed = closed_frames(gripper)
    except ValueError:
        return [np.arange(length)]
    return [np.flatnonzero(closed), np.flatnonzero(~closed)]


def persistent_points(points_cam: FloatArray, counts: IntArray, frames: IntArray) -> FloatArray:
    """(P, 3) the camera-frame points of ``frames`` (of ``points_cam`` (T, N, 3), the first ``counts[t]``
    real) lying in voxels occupied in at least ``PERSISTENT_SHARE`` of those frames."""
    keys, owners = [], []
    for t in frames:
        v = np.floor(points_cam[t, : counts[t]] / VOXEL_M).astype(np.int64)
        keys.append(v)
        owners.append(np.full(len(v), t))
    vox = np.concatenate(keys)
    frame_of = np.concatenate(owners)
    _, voxel_id = np.unique(vox, axis=0, return_inverse=True)
    voxel_id = voxel_id.reshape(-1)
    pairs = np.unique(np.stack([voxel_id, frame_of], axis=1), axis=0)
    frames_per_voxel = np.bincount(pairs[:, 0], minlength=voxel_id.max() + 1)
    steady = frames_per_voxel >= PERSISTENT_SHARE * len(frames)
    points = np.concatenate([points_cam[t, : counts[t]] for t in frames])
    return points[steady[voxel_id]]


def camera_travel_m(T_base_cam: FloatArray, frames: IntArray) -> float:
    """The largest distance the camera centre gets from where it is at ``frames[0]``."""
    centres = T_base_cam[frames, :3, 3]
    return float(np.linalg.norm(centres - centres[0], axis=1).max())


def gripper_box_from_views(
    points_cam: FloatArray, counts: IntArray, T_base_cam: FloatArray, gripper: FloatArray | None
) -> Box:
    """The camera-frame box of the gripper's points (module docstring), from a wrist camera's clouds
    ``points_cam`` (T, N, 3) (first ``counts[t]`` real) at poses ``T_base_cam`` (T, 4, 4) and the gripper
    signal (T,) if any. Raises ``ValueError`` saying why when no run of frames shows it."""
    found, why = [], []
    for frames in gripper_runs(gripper, len(points_cam)):
        frames = frames[counts[frames] > 0]
        if len(frames) < MIN_FRAMES:
            why.append(f"a run of {len(frames)} frames is too short")
            continue
        travel = camera_travel_m(T_base_cam, frames)
        if travel < MIN_TRAVEL_M:
            why.append(f"the camera travels only {100 * travel:.1f} cm over frames {frames[0]}-{frames[-1]}")
            continue
        steady = persistent_points(points_cam, counts, frames)
        if len(steady):
            found.append(steady)
        else:
            why.append(f"no point stays fixed in the camera frame over frames {frames[0]}-{frames[-1]}")
    if not found:
        raise ValueError("; ".join(why))
    p = np.concatenate(found)
    return Box(min=tuple(p.min(axis=0) - MARGIN_M), max=tuple(p.max(axis=0) + MARGIN_M))
