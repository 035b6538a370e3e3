"""Visibility-aware optimisation (the paper's VAO): each generated frame keeps the points the camera sees.

The paper's steps, each generated frame ``t`` of each variant, and where they are here:

1. the camera's pose ``T'_base_cam(t)`` (``generated_camera_poses``): a wrist camera rides with the
   end-effector, ``T'_base_cam(t) = robot_motion(t) @ T_base_cam(t)`` for the robot's rigid motion in
   the base frame (``umigen.generation.plan``); a fixed camera stays where it is;
2. the transformed cloud ``P̂_t`` (``frame_points``): the source frame's points moved by their segments'
   motions (``sampler: voxel`` first thins the source frame on a voxel grid, once for every variant),
   with ``fill: fused`` the fused scene's parts valid at ``t`` (``umigen.generation.fused``);
3. crop (eq. ``proj_u``, ``visible_pc``): a point is kept when, seen from the camera,
   ``p_cam = T'_base_cam(t)^-1 p_base``, it lies in front of the camera, projects inside
   ``[0, W) × [0, H)`` and has depth in ``[near, far]`` (``umigen.geometry.visible_mask``);
4. occlusion (``occlusion: zbuffer``, the object-induced kind): also drop points hidden behind a nearer
   surface (below);
5. sample and pad (eq. ``fps``): farthest-point sampling to N, zero-padded with the kept count reported
   when fewer remain (``Clouds``). ``sampler: ordered`` orders each source frame's points by FPS once
   (``farthest_point_order``, of the points where they rest) and every variant keeps its first N
   visible points in that order (``first_in_order``): no FPS per generated frame, a larger coverage
   radius than exact FPS over the crop's edges (``bench/generate.py`` measures it).

For the crop, a source point is seen through ``T_cam_base @ motion`` of its segment, one pass over the
points; only the points a variant keeps are moved into the base frame (``FramePoints.base``, with the
arithmetic of ``segments.move_points``).

The options are the spec's ``vao`` (``schemas.generation.VaoSpec``: ``depth_range_m``, ``occlusion``,
``zbuffer_cell_px``, ``zbuffer_margin_m``, ``fill``, ``sampler``, ``voxel_m``). ``View.of`` resolves a
source's camera once (intrinsics, a known pose) and is the one check of it:
``job.load_job`` calls it before anything is generated, ``generate_variants`` when it generates; both
raise ``InputError``.

The z-buffer: every point stands for a disc of the surface it was sampled from, of radius its sampling
spacing ``s`` (the distance to its second-nearest neighbour), so it covers ``s · f / z`` pixels of the
image and spans the depths of its neighbours: ``[z, z + e]`` with ``e`` the largest depth difference to
its nearest neighbours (large on a surface seen at a grazing angle, small on one facing the camera).
Each point is splatted over its footprint into a depth buffer, whose cells are sized from the cloud's
density (half the median footprint, at least ``min_cell_px``), as the far end ``z + e`` of its disc; a
point is hidden when its own cell holds a depth nearer than its own by more than ``margin_m``. So a
surface sampled as the ingest samples it hides what lies behind it at any point count, and no surface
hides itself.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from schemas.arrays import BoolArray, F32Array, F64Array, FloatArray, I8Array, I32Array, I64Array, IntArray
from schemas.camera import Intrinsics
from schemas.episode import Episode
from schemas.errors import InputError
from schemas.generation import GenerationSpec, Occlusion, VaoSpec
from umigen.generation.segments import move_points
from umigen.generation.sources import SourceEpisode
from umigen.geometry import (
    apply,
    farthest_point_indices,
    farthest_point_order,
    invert,
    point_neighbours,
    project_points,
    visible_mask,
    voxel_downsample_indices,
)

if TYPE_CHECKING:
    from umigen.generation.fused import FusedScene

MAX_REACH_CELLS = 4
NEIGHBOURS = 4
GRADIENT_SAFETY = 2.0


def _splat_offsets(max_reach: int) -> tuple[IntArray, F64Array]:
    """Cell offsets (O, 2) of a disc of radius ``max_reach`` and each offset's distance (O,)."""
    r = np.arange(-max_reach, max_reach + 1)
    d = np.stack(np.meshgrid(r, r, indexing="ij"), -1).reshape(-1, 2)
    dist = np.hypot(d[:, 0], d[:, 1])
    keep = dist <= max_reach + 0.5
    return d[keep], dist[keep]


_OFFSETS, _OFFSET_DIST = _splat_offsets(MAX_REACH_CELLS)


@dataclasses.dataclass(frozen=True)
class Surfels:
    """How a cloud of M points samples its surfaces: each point's ``spacing_m`` (M,) and the indices of
    its nearest neighbours ``neighbours`` (M, K). Rigid motions of the cloud's parts keep both."""

    spacing_m: F64Array
    neighbours: I64Array

    @classmethod
    def of(cls, points: FloatArray) -> Surfels:
        """Measured on ``points`` (M, 3)."""
        dist, idx = point_neighbours(points, NEIGHBOURS)
        return cls(dist[:, 1], idx)

    def __add__(self, other: Surfels) -> Surfels:
        """The surfels of two clouds concatenated (``other``'s indices shifted past ``self``'s)."""
        return Surfels(
            np.concatenate([self.spacing_m, other.spacing_m]),
            np.concatenate([self.neighbours, other.neighbours + len(self.spacing_m)]),
        )

    def depth_gradient(self, uv: FloatArray, z: FloatArray) -> F64Array:
        """(M,) metres of depth per pixel: how fast the surface around each point recedes in the image,
        the slope of the plane through the point fitted (least squares) to its neighbours' depths over
        their pixel offsets, for the points' pixel coords ``uv`` (M, 2) and depths ``z`` (M,). Where the
        neighbours lie on one line, the largest depth change over pixel distance to one of them."""
        d = uv[self.neighbours] - uv[:, None]
        dz = z[self.neighbours] - z[:, None]
        d = np.nan_to_num(d, nan=0.0)
        dz = np.nan_to_num(dz, nan=0.0)
        a, b, c = (d[..., 0] ** 2).sum(1), (d[..., 0] * d[..., 1]).sum(1), (d[..., 1] ** 2).sum(1)
        ru, rv = (d[..., 0] * dz).sum(1), (d[..., 1] * dz).sum(1)
        det = a * c - b * b
        ok = det > 1e-6 * np.maximum(a * c, 1e-12)
        with np.errstate(divide="ignore", invalid="ignore"):
            gu = np.where(ok, (c * ru - b * rv) / det, 0.0)
            gv = np.where(ok, (a * rv - b * ru) / det, 0.0)
            steepest = np.abs(dz) / np.maximum(np.linalg.norm(d, axis=-1), 0.5)
        return np.where(ok, np.hypot(gu, gv), steepest.max(axis=1))


def footprint_px(spacing_m: FloatArray, z: FloatArray, intrinsics: Intrinsics) -> F64Array:
    """(M,) each point's footprint radius in pixels, ``s · f / z``; a point without neighbours (``s``
    infinite) takes the median footprint."""
    f = 0.5 * (intrinsics.fx + intrinsics.fy)
    with np.errstate(invalid="ignore"):
        r = spacing_m * f / z
    finite = np.isfinite(r)
    if not finite.all():
        r = np.where(finite, r, np.median(r[finite]) if finite.any() else 1.0)
    return r


def zbuffer_mask(
    uv: FloatArray,
    z: FloatArray,
    gradient: FloatArray,
    spacing_m: FloatArray,
    intrinsics: Intrinsics,
    min_cell_px: float = 1.0,
    margin_m: float = 0.01,
) -> BoolArray:
    """(M,) bool: which in-view points (pixel coords ``uv`` (M, 2), depth ``z`` (M,), depth gradient
    ``gradient`` (M,) in metres per pixel, sampling spacing ``spacing_m`` (M,)) no nearer surface hides
    (module docstring)."""
    r_px = footprint_px(spacing_m, z, intrinsics)
    cell = max(float(min_cell_px), 0.5 * float(np.median(r_px)))
    w, h = int(np.ceil(intrinsics.width / cell)), int(np.ceil(intrinsics.height / cell))
    pad = MAX_REACH_CELLS
    cu = np.minimum((uv[:, 0] / cell).astype(np.int64), w - 1) + pad
    cv = np.minimum((uv[:, 1] / cell).astype(np.int64), h - 1) + pad
    reach = np.minimum(r_px / cell, MAX_REACH_CELLS)
    stride = w + 2 * pad
    nearest = np.full((h + 2 * pad) * stride, np.inf)
    own = cv * stride + cu
    for (dv, du), dist in zip(_OFFSETS, _OFFSET_DIST, strict=True):
        splat = reach + 0.5 >= dist
        far_end = z[splat] + GRADIENT_SAFETY * gradient[splat] * (dist + 0.5) * cell
        np.minimum.at(nearest, own[splat] + dv * stride + du, far_end)
    return z <= nearest[own] + margin_m


def visible_points(
    points_cam: FloatArray,
    intrinsics: Intrinsics,
    depth_range_m: tuple[float, float],
    occlusion: Occlusion = "none",
    surfels: Surfels | None = None,
    min_cell_px: float = 1.0,
    margin_m: float = 0.01,
) -> I64Array:
    """Indices (K,) of the camera-frame points (M, 3) the camera sees (``surfels``: how they sample their
    surfaces, needed by ``zbuffer``; default: measured on these points)."""
    return visible_subsets(
        points_cam[None], intrinsics, depth_range_m, occlusion, surfels, min_cell_px, margin_m
    )[0]


def visible_subsets(
    points_cam: FloatArray,
    intrinsics: Intrinsics,
    depth_range_m: tuple[float, float],
    occlusion: Occlusion = "none",
    surfels: Surfels | None = None,
    min_cell_px: float = 1.0,
    margin_m: float = 0.01,
) -> list[I64Array]:
    """Per batch row, the indices of the camera-frame points (B, M, 3) the camera sees; ``surfels`` of
    the M points is shared by the rows (they are rigid motions of one cloud's parts)."""
    if occlusion == "zbuffer" and surfels is None:
        surfels = Surfels.of(points_cam[0])
    occluding = surfels if occlusion == "zbuffer" else None
    masks = visible_mask(points_cam, intrinsics, depth_range_m)
    out: list[I64Array] = []
    for b, mask in enumerate(masks):
        idx = np.flatnonzero(mask)
        if occluding is not None and idx.size:
            uv, z = project_points(points_cam[b], intrinsics)
            gradient = occluding.depth_gradient(uv, z)[idx]
            seen = zbuffer_mask(
                uv[idx], z[idx], gradient, occluding.spacing_m[idx], intrinsics, min_cell_px, margin_m
            )
            idx = idx[seen]
        out.append(idx)
    return out


def vao_intrinsics(spec: GenerationSpec, episode: Episode) -> Intrinsics | None:
    """The camera VAO projects through: the spec's ``vao.intrinsics``, else the source episode's."""
    return spec.vao.intrinsics or episode.meta.intrinsics


def generated_camera_poses(T_base_cam: F64Array, wrist: bool, robot_motion: F64Array) -> F64Array:
    """(B, T, 4, 4) ``T'_base_cam`` of every generated frame, for a camera at ``T_base_cam`` (T, 4, 4) in
    the source (``sources.camera_poses``) and robot motions ``robot_motion`` (B, T, 4, 4): a wrist camera
    rides with the end-effector, ``robot_motion(t) @ T_base_cam(t)``; a fixed camera stays."""
    if not wrist:
        return np.broadcast_to(T_base_cam, robot_motion.shape)
    return robot_motion @ T_base_cam


@dataclasses.dataclass(frozen=True)
class View:
    """One source episode's camera as VAO sees through it: ``intrinsics`` and the spec's ``options``
    (its pose is the source's ``T_base_cam``, which ``of`` checks is known)."""

    intrinsics: Intrinsics
    options: VaoSpec

    @classmethod
    def of(cls, spec: GenerationSpec, src: SourceEpisode, where: Path | str = "<spec>") -> View:
        """``src``'s view under ``spec``; ``InputError`` naming the spec ``where`` and its field when the
        intrinsics or the camera's pose are unknown."""
        intrinsics = vao_intrinsics(spec, src.episode)
        if intrinsics is None:
            raise InputError(where, "vao.intrinsics", "required: the source episodes carry none")
        if src.T_base_cam is None:
            raise InputError(
                where, "vao.camera", f"episode {src.episode.meta.episode_id}: wrist camera pose unknown"
            )
        return cls(intrinsics, spec.vao)

    def sees(self, points_cam: FloatArray, surfels: Surfels | None) -> list[I64Array]:
        """Per batch row, the indices of the camera-frame points (B, M, 3) the camera sees: the crop,
        then the occlusion the options ask for (``surfels``: of the M points, for ``zbuffer``)."""
        o = self.options
        return visible_subsets(
            points_cam,
            self.intrinsics,
            o.depth_range_m,
            o.occlusion,
            surfels,
            o.zbuffer_cell_px,
            o.zbuffer_margin_m,
        )


@dataclasses.dataclass(frozen=True)
class Clouds:
    """B × T fixed-size clouds: ``points`` (B, T, n, 6) float32, xyz (base frame) + rgb, of which the
    first ``counts`` (B, T) int32 are real and the rest zeros."""

    points: F32Array
    counts: I32Array

    @classmethod
    def zeros(cls, B: int, T: int, n: int) -> Clouds:
        return cls(np.zeros((B, T, n, 6), dtype=np.float32), np.zeros((B, T), dtype=np.int32))

    def sample(self, b: int, t: int, points_base: FloatArray, rgb: FloatArray, candidates: IntArray) -> None:
        """Cloud ``(b, t)``: farthest-point samples of the ``candidates`` (K,) among ``points_base``
        (M, 3) with colours ``rgb`` (M, 3), zero-padded past the kept count (eq. ``fps``)."""
        idx = candidates[farthest_point_indices(points_base[candidates], self.points.shape[2])]
        self.put(b, t, points_base[idx], rgb[idx])

    def put(self, b: int, t: int, points_base: FloatArray, rgb: FloatArray) -> None:
        """Cloud ``(b, t)``: ``points_base`` (K, 3) with colours ``rgb`` (K, 3), K at most n, zero-padded."""
        k = len(points_base)
        self.points[b, t, :k, :3] = points_base
        self.points[b, t, :k, 3:] = rgb
        self.counts[b, t] = k

    def seen_from(self, b: int, T_base_cam: FloatArray) -> F32Array:
        """(T, n, 6) cloud ``b`` in the camera frame at ``T_base_cam`` (T, 4, 4), padding zero."""
        points_cam = self.points[b].copy()
        points_cam[..., :3] = apply(invert(T_base_cam), self.points[b, ..., :3])
        padding = np.arange(self.points.shape[2])[None, :] >= self.counts[b][:, None]
        points_cam[padding] = 0.0
        return points_cam


@dataclasses.dataclass(frozen=True)
class FramePoints:
    """``P̂_t`` of B variants at one frame, seen from their cameras: ``points_cam`` (B, M, 3), ``rgb``
    (M, 3) and ``surfels`` of the M points when the z-buffer needs them. The first K points are the
    source frame's ``source_xyz`` (K, 3) with segment ``labels`` (K,), moved by the variants' segment
    motions ``motion`` (B, S, 4, 4); the rest are the fused parts' points, ``fused_base`` (B, M - K, 3)
    already moved. Only the points a variant keeps are moved into the base frame (``base``). ``rest``
    (M, 3): the M points where they lie in the source (the fused parts' as fused)."""

    points_cam: F64Array
    rgb: FloatArray
    surfels: Surfels | None
    rest: F64Array
    source_xyz: F64Array
    labels: I8Array
    motion: F64Array
    fused_base: F64Array

    def base(self, b: int, idx: IntArray) -> F64Array:
        """(len(idx), 3) float64: points ``idx`` of variant ``b`` in the base frame."""
        K = len(self.source_xyz)
        own, fused = idx[idx < K], idx[idx >= K]
        moved = move_points(self.source_xyz[own][None], self.labels[own][None], self.motion[b, None, None])
        out = np.empty((len(idx), 3))
        out[idx < K] = moved[0, 0]
        out[idx >= K] = self.fused_base[b, fused - K]
        return out


def frame_points(
    view: View,
    src: SourceEpisode,
    labels: I8Array,
    segment_motion: F64Array,
    T_cam_base: F64Array,
    fused: FusedScene | None,
    t: int,
) -> FramePoints:
    """Step 2 of the module docstring at frame ``t``, for segment ``labels`` (T, N) of the source's points,
    the variants' segment motions ``segment_motion`` (B, T, S, 4, 4) and their cameras ``T_cam_base``
    (B, 4, 4) at ``t``. A source point is seen through its segment's motion and the camera at once,
    ``T_cam_base @ motion``: one pass over the points per segment."""
    ep, o = src.episode, view.options
    keep = np.arange(int(ep.point_count[t]))
    if o.sampler == "voxel":
        keep = voxel_downsample_indices(ep.point_cloud[t, keep, :3], o.voxel_m)
    xyz = ep.point_cloud[t, keep, :3].astype(np.float64)
    label: I8Array = labels[t, keep]
    motion = segment_motion[:, t]
    parts = fused.at(t, motion) if fused is not None else []
    rest = [xyz, *(p.points[:, :3] for p in fused.valid(t))] if fused is not None else [xyz]
    fused_base = np.concatenate([p[0] for p in parts], axis=1) if parts else np.zeros((len(motion), 0, 3))
    points_cam = np.empty((len(motion), len(xyz) + fused_base.shape[1], 3))
    for segment in np.unique(label):
        mine = np.flatnonzero(label == segment)
        points_cam[:, mine] = apply(T_cam_base @ motion[:, segment], xyz[mine])
    points_cam[:, len(xyz) :] = apply(T_cam_base, fused_base)
    surfels = [Surfels.of(xyz)] if o.occlusion == "zbuffer" else []
    return FramePoints(
        points_cam,
        np.concatenate([ep.point_cloud[t, keep, 3:], *(p[1] for p in parts)]),
        functools.reduce(operator.add, surfels + [p[2] for p in parts]) if surfels else None,
        np.concatenate(rest),
        xyz,
        label,
        motion,
        fused_base,
    )


def vao_clouds(
    view: View,
    src: SourceEpisode,
    labels: I8Array,
    segment_motion: F64Array,
    T_base_cam: F64Array,
    fused: FusedScene | None,
    n: int,
) -> Clouds:
    """Steps 2–5 of the module docstring at every frame of B variants with segment motions
    ``segment_motion`` (B, T, S, 4, 4) and camera poses ``T_base_cam`` (B, T, 4, 4), sampled to ``n``
    points."""
    B, T = segment_motion.shape[:2]
    clouds = Clouds.zeros(B, T, n)
    T_cam_base = invert(T_base_cam)
    for t in range(T):
        frame = frame_points(view, src, labels, segment_motion, T_cam_base[:, t], fused, t)
        seen = view.sees(frame.points_cam, frame.surfels)
        if view.options.sampler == "ordered":
            rank = np.empty(len(frame.rest), dtype=np.int64)
            rank[farthest_point_order(frame.rest)] = np.arange(len(frame.rest))
            for b, visible in enumerate(seen):
                kept = first_in_order(visible, rank, n)
                clouds.put(b, t, frame.base(b, kept), frame.rgb[kept])
            continue
        for b, visible in enumerate(seen):
            clouds.sample(b, t, frame.base(b, visible), frame.rgb[visible], np.arange(len(visible)))
    return clouds


def first_in_order(candidates: IntArray, rank: IntArray, n: int) -> IntArray:
    """The ``n`` of ``candidates`` (K,) lowest in ``rank`` (each point's place in an ordering), in that
    order (all of them when K <= n)."""
    r = rank[candidates]
    if len(r) > n:
        lowest = np.argpartition(r, n - 1)[:n]
        candidates, r = candidates[lowest], r[lowest]
    return candidates[np.argsort(r)]
