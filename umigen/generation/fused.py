"""A scene fused over every source frame, to fill in what one source frame's camera never saw.

The static scene is the union of every frame's STATIC points (voxel-thinned); each object's cloud is
the union of its points over the frames before it is attached. At a generated frame these are moved
like their segments (the scene stays, free objects move with their placement) and offered to VAO with
the frame's own points, so a generated viewpoint sees surfaces that other source frames observed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.annotation import Annotation
from umigen.generation.segments import OBJECT, STATIC
from umigen.generation.sources import SourceEpisode
from umigen.geometry import voxel_downsample_indices

FUSED_VOXEL_M = 0.005


@dataclasses.dataclass(frozen=True)
class FusedScene:
    """Static points (S, 6) and per object (O_k, 6) with the frame from which object k is attached."""

    static: np.ndarray
    objects: list[np.ndarray]
    attach: list[int]

    def at(self, t: int, M_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fused points at frame ``t`` for B variants with segment motions ``M_t`` (B, S, 4, 4):
        xyz (B, P, 3) and rgb (P, 3)."""
        parts = [(self.static, STATIC)]
        parts += [(obj, OBJECT + k) for k, obj in enumerate(self.objects) if t < self.attach[k]]
        xyz = np.concatenate(
            [
                np.einsum("bij,pj->bpi", M_t[:, s, :3, :3], pts[:, :3]) + M_t[:, None, s, :3, 3]
                for pts, s in parts
            ],
            axis=1,
        )
        return xyz, np.concatenate([pts[:, 3:] for pts, _ in parts])


def _thin(points: np.ndarray) -> np.ndarray:
    return points[voxel_downsample_indices(points[:, :3], FUSED_VOXEL_M)]


def fused_scene(
    ann: Annotation, src: SourceEpisode, labels: np.ndarray, attach: dict[str, int]
) -> FusedScene:
    cloud = src.episode.point_cloud.astype(np.float64)
    T, N = cloud.shape[:2]
    valid = np.arange(N)[None, :] < src.episode.point_count[:, None]
    static = _thin(cloud[(labels == STATIC) & valid])
    objects, starts = [], []
    for k, obj in enumerate(ann.objects):
        until = attach.get(obj.name, T)
        objects.append(_thin(cloud[:until][(labels[:until] == OBJECT + k) & valid[:until]]))
        starts.append(until)
    return FusedScene(static=static, objects=objects, attach=starts)
