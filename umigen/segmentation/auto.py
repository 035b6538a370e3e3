"""Automatic annotation: stages from gripper events, objects from the scene seen before the grasp.

- **Objects**: the frames before the gripper closes are gathered into one base-frame cloud (a wrist
  camera may come upon the object only during the approach), less each frame's points near that
  frame's end-effector, keeping the voxels seen in several frames: the scene stays put, the gripper's
  own fingers move with the end-effector. The
  table is its dominant plane (RANSAC, Open3D ``segment_plane``); points well above it are clustered
  (DBSCAN, Open3D ``cluster_dbscan``). The manipulated object is the cluster nearest the end-effector
  when the gripper closes, and must lie within the threshold distance of it (else the episode is
  refused, with the distance); the target is the other cluster nearest it when the gripper opens again.
- **Stages**: the gripper's close and open events, widened by an end-effector-to-object distance
  threshold: the grasp skill runs from the first frame of the approach that stays within the threshold
  of the object until the end-effector leaves that neighbourhood of the object's first position; the
  place skill runs from the first frame of the approach that stays within the threshold of the target
  until the end. Motion stages fill the rest.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from schemas.annotation import Annotation, Box, ObjectLabel, Stage
from schemas.arrays import BoolArray, FloatArray
from schemas.episode import Episode
from umigen.geometry import persistent_voxel_indices, pose7_to_matrix

PLANE_DISTANCE_M = 0.005
ABOVE_PLANE_M = 0.006
CLUSTER_EPS_M = 0.025
CLUSTER_MIN_POINTS = 8
BOX_MARGIN_M = 0.01
FINGER_RADIUS_M = 0.08  # the gripper's reach around its TCP (the example's finger rears: 78 mm)
SCENE_VOXEL_M = 0.004
SCENE_FRAMES = 16
SCENE_MIN_VIEWS = 2


def closed_frames(gripper: FloatArray, closed_when: Literal["low", "high"] = "low") -> BoolArray:
    """(T,) bool: the frames the gripper is closed, its signal on the ``closed_when`` side of the middle
    of its range. Raises ``ValueError`` when the signal never changes."""
    g = np.asarray(gripper, dtype=np.float64)
    span = g.max() - g.min()
    if span <= 0:
        raise ValueError("the gripper never changes: no grasp to annotate")
    return (g - g.min()) / span < 0.5 if closed_when == "low" else (g - g.min()) / span > 0.5


def gripper_events(
    gripper: FloatArray, closed_when: Literal["low", "high"] = "low"
) -> tuple[int, int | None]:
    """``(close, open)``: the first frame the gripper is closed after being open, then open again."""
    return closing_events(closed_frames(gripper, closed_when))


def closing_events(closed: BoolArray) -> tuple[int, int | None]:
    """``gripper_events`` of a (T,) bool closed-state array."""
    first_open = int(np.argmax(~closed))
    if closed[first_open]:
        raise ValueError("the gripper is never open")
    after = np.flatnonzero(closed[first_open:])
    if after.size == 0:
        raise ValueError("the gripper never closes")
    close = first_open + int(after[0])
    reopened = np.flatnonzero(~closed[close:])
    return close, (close + int(reopened[0])) if reopened.size else None


def scene_before(ep: Episode, ee_xyz: np.ndarray, frames: int) -> np.ndarray:
    """(M, 3) what stays put in the base frame over frames ``[0, frames)`` of ``ep``: of up to
    ``SCENE_FRAMES`` of them, evenly spread, the points farther than ``FINGER_RADIUS_M`` from that
    frame's end-effector (``ee_xyz`` (T, 3)), one per ``SCENE_VOXEL_M`` voxel seen in at least
    ``SCENE_MIN_VIEWS`` of those frames (the gripper's own points move with it, so theirs are not)."""
    use = np.unique(np.linspace(0, frames - 1, min(frames, SCENE_FRAMES)).round().astype(np.int64))
    xyz = ep.point_cloud[use, :, :3].astype(np.float64)
    valid = np.arange(ep.num_points)[None, :] < ep.point_count[use, None]
    keep = valid & (np.linalg.norm(xyz - ee_xyz[use, None], axis=-1) >= FINGER_RADIUS_M)
    frame = np.broadcast_to(np.arange(len(use))[:, None], keep.shape)[keep]
    points = xyz[keep]
    views = min(SCENE_MIN_VIEWS, len(use))
    return points[persistent_voxel_indices(points, frame, SCENE_VOXEL_M, views)]


def detect_objects(
    points: np.ndarray, ee_xyz: np.ndarray, close: int, open_: int | None, threshold_m: float
) -> list[ObjectLabel]:
    """Manipulated (and target) object boxes from the scene before the grasp (N, 3), base frame.

    ``ee_xyz`` (T, 3) is the end-effector trajectory; ``close``/``open_`` the gripper event frames. No
    cluster within ``threshold_m`` of the end-effector at ``close`` is a ValueError naming the distance.
    """
    import open3d as o3d  # 0.4-0.6 s to import: only specs that ask for automatic annotation pay it

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    o3d.utility.random.seed(0)
    plane, _ = pcd.segment_plane(PLANE_DISTANCE_M, 3, 500)
    a, b, c, d = plane
    if c < 0:
        a, b, c, d = -a, -b, -c, -d
    height = (points @ np.array([a, b, c]) + d) / np.linalg.norm([a, b, c])
    above = np.flatnonzero(height > ABOVE_PLANE_M)
    before = f"the frames before the grasp (0-{close - 1})"
    if above.size == 0:
        raise ValueError(f"no points above the table plane in {before}")
    sub = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[above].astype(np.float64)))
    labels = np.asarray(sub.cluster_dbscan(CLUSTER_EPS_M, CLUSTER_MIN_POINTS))
    clusters = [above[labels == k] for k in range(labels.max() + 1)]
    if not clusters:
        raise ValueError(f"no object clusters above the table in {before}")
    reach = [np.linalg.norm(points[c] - ee_xyz[close], axis=1).min() for c in clusters]
    grasped = int(np.argmin(reach))
    if reach[grasped] > threshold_m:
        raise ValueError(
            f"no object within {threshold_m} m of the end-effector when the gripper closes (frame "
            f"{close}): the nearest one seen in {before} is {reach[grasped]:.3f} m away"
        )
    out = [_label("object", "manipulated", points[clusters[grasped]], height[clusters[grasped]])]
    if open_ is not None and len(clusters) > 1:
        dist = [float(np.linalg.norm(points[c].mean(0)[:2] - ee_xyz[open_, :2])) for c in clusters]
        dist[grasped] = np.inf
        target = int(np.argmin(dist))
        out.append(_label("target", "target", points[clusters[target]], height[clusters[target]]))
    return out


def _label(
    name: str, role: Literal["manipulated", "target"], pts: np.ndarray, height: np.ndarray
) -> ObjectLabel:
    lo, hi = pts.min(0) - BOX_MARGIN_M, pts.max(0) + BOX_MARGIN_M
    lo[2] = pts[:, 2].min() - (height.min() - ABOVE_PLANE_M * 0.5)
    return ObjectLabel(name=name, role=role, box=Box(min=tuple(lo), max=tuple(hi)))


def approach_start(dist: np.ndarray, event: int, threshold: float) -> int:
    """First frame of the run up to ``event`` during which ``dist`` stays within ``threshold``."""
    outside = np.flatnonzero(dist[: event + 1] > threshold)
    return int(outside[-1]) + 1 if outside.size else 0


def detect_stages(
    ee_xyz: np.ndarray, objects: list[ObjectLabel], close: int, open_: int | None, threshold_m: float
) -> list[Stage]:
    """Motion / skill stages around the gripper events (see the module docstring)."""
    T = len(ee_xyz)
    obj = objects[0]
    centre = (np.asarray(obj.box.min) + np.asarray(obj.box.max)) / 2
    dist = np.linalg.norm(ee_xyz - centre, axis=1)
    # the skill always holds the grasp frame, even when the end-effector closes beyond the radius
    s1 = min(approach_start(dist, close, threshold_m), close)
    left = np.flatnonzero(dist[close + 1 :] > threshold_m)
    e1 = close + 1 + int(left[0]) if left.size else T
    stages = []
    if s1 > 0:
        stages.append(Stage(kind="motion", start=0, end=s1))
    stages.append(
        Stage(kind="skill", start=s1, end=e1, object=obj.name, grasp_frame=close, release_frame=open_)
    )
    if e1 < T and len(objects) > 1 and open_ is not None:
        tgt = objects[1]
        tc = (np.asarray(tgt.box.min) + np.asarray(tgt.box.max)) / 2
        tdist = np.linalg.norm(ee_xyz[:, :2] - tc[:2], axis=1)
        s2 = max(approach_start(tdist, open_, threshold_m), e1 + 1)
        if s2 < T:  # else the episode ends before the target is reached: no skill on it
            stages.append(Stage(kind="motion", start=e1, end=s2))
            stages.append(Stage(kind="skill", start=s2, end=T, object=tgt.name))
            return stages
    if e1 < T:
        stages.append(Stage(kind="motion", start=e1, end=T))
    return stages


def auto_annotation(
    ep: Episode, *, threshold_m: float = 0.06, closed_when: Literal["low", "high"] = "low"
) -> Annotation:
    """Annotate an episode with ``ee_pose`` and ``gripper`` from its data alone."""
    if ep.ee_pose is None or ep.gripper is None:
        raise ValueError(f"episode {ep.meta.episode_id}: automatic annotation needs ee_pose and gripper")
    ee_xyz = pose7_to_matrix(ep.ee_pose)[:, :3, 3]
    close, open_ = gripper_events(ep.gripper, closed_when)
    objects = detect_objects(scene_before(ep, ee_xyz, close), ee_xyz, close, open_, threshold_m)
    stages = detect_stages(ee_xyz, objects, close, open_, threshold_m)
    return Annotation(episode_id=ep.meta.episode_id, length=ep.length, stages=stages, objects=objects)
