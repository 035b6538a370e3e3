"""A scene fused over the source's frames, to fill in what one source frame's camera never saw.

Every part of the scene is fused only over the frames in which it is in one state, and offered only at
generated frames in that state, so a fused cloud holds nothing the camera could not see at that moment:

- the static scene: every frame's ``STATIC`` points, at every frame;
- object ``k`` at rest: its points over each run of frames in which it rests in the source (before it is
  carried; a pushed object before and after each push, not while it moves), offered within that run;
- object ``k`` set down: its points from its release on, offered from its release on.

The robot's points (``ROBOT``: the gripper and what it carries) are never fused. A part keeps one point
per ``FUSED_VOXEL_M`` voxel, and only voxels observed in at least ``MIN_FRAMES`` of its frames (or all of
them, in a shorter run): a surface at rest is seen at the same place frame after frame, while points
labelled at rest that in truth move (a box drawn too tight leaves part of a carried object outside it)
sweep through space and are left out. At a generated frame each part moves like its segment and is
offered to VAO with the frame's own points (z-buffered, so a fused surface behind a nearer one stays
hidden); each point keeps the spacing of its part's sampling, which sizes its footprint in the depth
buffer.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.annotation import Annotation
from schemas.arrays import F64Array, FloatArray, I8Array, IntArray
from schemas.generation import Rest
from umigen.generation.segments import STATIC, carries, moving_spans, real_points, released, resting
from umigen.generation.sources import SourceEpisode
from umigen.generation.vao import Surfels
from umigen.geometry import apply, persistent_voxel_indices

FUSED_VOXEL_M = 0.005
MIN_FRAMES = 3


@dataclasses.dataclass(frozen=True)
class FusedPart:
    """Points (P, 6) of segment ``segment``, offered at generated frames ``[start, end)``, and how they
    sample their surfaces."""

    points: F64Array
    segment: int
    start: int
    end: int
    surfels: Surfels


@dataclasses.dataclass(frozen=True)
class FusedScene:
    parts: list[FusedPart]

    def valid(self, t: int) -> list[FusedPart]:
        """The parts offered at generated frame ``t``."""
        return [p for p in self.parts if p.start <= t < p.end]

    def at(self, t: int, segment_motion: FloatArray) -> list[tuple[F64Array, F64Array, Surfels]]:
        """The parts valid at frame ``t`` for B variants with segment motions ``segment_motion``
        (B, S, 4, 4) at that frame: per part, xyz (B, P, 3) base frame, rgb (P, 3) and its surfels."""
        return [
            (apply(segment_motion[:, p.segment], p.points[:, :3]), p.points[:, 3:], p.surfels)
            for p in self.valid(t)
        ]


def steady_points(points: F64Array, frame_of: IntArray, min_frames: int) -> F64Array:
    """One point (the first) of each ``FUSED_VOXEL_M`` voxel of ``points`` (P, 6) observed in at least
    ``min_frames`` distinct frames (``frame_of`` (P,): each point's frame)."""
    return points[persistent_voxel_indices(points[:, :3], frame_of, FUSED_VOXEL_M, min_frames)]


def _runs(start: int, end: int, gaps: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """``[start, end)`` less the ``gaps``, as maximal runs."""
    out: list[tuple[int, int]] = []
    at = start
    for g0, g1 in sorted(gaps):
        if g0 > at:
            out.append((at, min(g0, end)))
        at = max(at, g1)
    if at < end:
        out.append((at, end))
    return [(a, b) for a, b in out if a < b]


def fused_scene(ann: Annotation, src: SourceEpisode, labels: I8Array, rest: Rest) -> FusedScene:
    """The parts of the module docstring for a source with segment ``labels`` (T, N)."""
    cloud = src.episode.point_cloud.astype(np.float64)
    T = cloud.shape[0]
    valid = real_points(src.episode)
    K = len(ann.objects)
    held = carries(ann, rest)

    def part(segment: int, start: int, end: int) -> FusedPart:
        mask = (labels[start:end] == segment) & valid[start:end]
        frame_of = np.nonzero(mask)[0]
        points = steady_points(cloud[start:end][mask], frame_of, min(MIN_FRAMES, end - start))
        return FusedPart(points, segment, start, end, Surfels.of(points[:, :3]))

    parts = [part(STATIC, 0, T)]
    for k, obj in enumerate(ann.objects):
        carry = held.get(obj.name)
        rest_end = carry.start if carry is not None else T
        parts += [part(resting(k), a, b) for a, b in _runs(0, rest_end, moving_spans(ann, obj.name))]
        if carry is not None and carry.released_within(T):
            parts.append(part(released(k, K), carry.end, T))
    return FusedScene([p for p in parts if len(p.points)])
