"""An episode's frames as picture layers: coloured by segment (given labels) or by the cloud's own
colour, the camera frustum where the camera pose and intrinsics are known, and its timeline."""

from __future__ import annotations

import numpy as np

from schemas.annotation import Annotation
from schemas.episode import Episode
from umigen.geometry import pose7_to_matrix
from umigen.viz.layers import Box3, FrameLayers, Timeline, frustum_edges
from umigen.viz.palette import segment_colours


def frustum(ep: Episode, t: int, T_base_cam: np.ndarray | None = None) -> np.ndarray | None:
    """The camera's view pyramid at frame ``t`` (from ``T_base_cam`` or the episode's ``cam_pose``)."""
    if ep.meta.intrinsics is None:
        return None
    if T_base_cam is not None:
        return frustum_edges(T_base_cam, ep.meta.intrinsics)
    if ep.cam_pose is not None:
        return frustum_edges(pose7_to_matrix(ep.cam_pose[t].astype(np.float64)), ep.meta.intrinsics)
    return None


def episode_frame(
    ep: Episode, t: int, labels: np.ndarray | None = None, boxes: tuple[Box3, ...] = (), title: str = ""
) -> FrameLayers:
    """Frame ``t``'s real points, by segment when ``labels`` (T, N) are given, else by their colour."""
    m = int(ep.point_count[t])
    xyz = ep.point_cloud[t, :m, :3]
    if labels is not None:
        colours = segment_colours(labels[t, :m])
    else:
        colours = np.clip(ep.point_cloud[t, :m, 3:], 0, 255).astype(np.uint8)
    return FrameLayers(xyz, colours, boxes=boxes, frustum=frustum(ep, t), title=title)


def variant_frame(
    xyz: np.ndarray,
    labels: np.ndarray,
    real: np.ndarray,
    visible: np.ndarray,
    ep: Episode,
    t: int,
    T_base_cam: np.ndarray | None,
    boxes: tuple[Box3, ...] = (),
    title: str = "",
) -> FrameLayers:
    """A generated frame before sampling: visible points (T, N) by segment, the others grey."""
    keep, drop = real[t] & visible[t], real[t] & ~visible[t]
    cam = T_base_cam[t] if T_base_cam is not None else None
    return FrameLayers(
        xyz[t, keep],
        segment_colours(labels[t, keep]),
        removed=xyz[t, drop],
        boxes=boxes,
        frustum=frustum(ep, t, cam),
        title=title,
    )


def timeline(ep: Episode, annotation: Annotation | None = None) -> Timeline:
    """Stages (when annotated) and the gripper opening (``gripper``, else the state's last dim)."""
    gripper = (
        ep.gripper if ep.gripper is not None else (ep.agent_pos[:, -1] if ep.agent_pos.shape[1] else None)
    )
    if annotation is None:
        return Timeline.of(ep.length, gripper=gripper)
    names = [o.name for o in annotation.objects]
    return Timeline.of(ep.length, annotation.stages, names, gripper)
