"""Per-frame segment labels of a source episode's points, computed once and shared by every variant.

Label ``ROBOT`` moves with the robot (``R_t``), ``STATIC`` stays put, ``OBJECT + k`` moves with object
``k`` (``X_k``). An object is free until its skill stage begins (``rest: robot``: from then on it is part
of the rest, which moves with the robot, as DemoGen does) or until its grasp frame (``rest: static``:
from then on its points are found in its first-frame box carried along by the end-effector).
"""

from __future__ import annotations

import numpy as np

from schemas.annotation import Annotation, Box
from umigen.generation.sources import SourceEpisode
from umigen.geometry import apply, invert
from umigen.segmentation.boxes import in_box

ROBOT, STATIC, OBJECT = 0, 1, 2


def attach_frames(ann: Annotation, rest: str) -> dict[str, int]:
    """Object name → first frame at which it moves with the end-effector (absent: never)."""
    out = {}
    for stage in ann.stages:
        if stage.kind == "skill" and ann.object(stage.object).role == "manipulated":
            frame = (
                stage.start
                if rest == "robot"
                else (stage.grasp_frame if stage.grasp_frame is not None else stage.start)
            )
            out.setdefault(stage.object, frame)
    return out


def segment_labels(
    ann: Annotation, src: SourceEpisode, rest: str, gripper_box_cam: Box | None = None
) -> np.ndarray:
    """(T, N) int8 labels of the source cloud's points."""
    ep = src.episode
    xyz = ep.point_cloud[..., :3]
    T, N = xyz.shape[:2]
    labels = np.full((T, N), ROBOT if rest == "robot" else STATIC, dtype=np.int8)
    if rest == "static" and gripper_box_cam is not None and ep.point_cloud_cam is not None:
        labels[in_box(ep.point_cloud_cam[..., :3], gripper_box_cam)] = ROBOT
    attach = attach_frames(ann, rest)
    for k in reversed(range(len(ann.objects))):
        obj = ann.objects[k]
        start = attach.get(obj.name, T)
        labels[:start][in_box(xyz[:start], obj.box)] = OBJECT + k
        if rest == "static" and start < T:
            back = src.T_base_ee[start] @ invert(src.T_base_ee[start:])
            carried = in_box(apply(back, xyz[start:].astype(np.float64)), obj.box)
            labels[start:][carried] = ROBOT
    valid = np.arange(N)[None, :] < ep.point_count[:, None]
    labels[~valid] = STATIC
    return labels
