"""Visibility-aware optimisation: keep the points a camera at ``T_base_cam`` sees, then sample N.

A point is kept when it lies in front of the camera, projects inside ``[0, W) × [0, H)`` and has depth
in ``[near, far]`` (paper eq. for VAO). ``zbuffer`` also drops points hidden behind a nearer surface
(object-induced occlusion). Every point stands for a disc of the surface it was sampled from, of radius
its sampling spacing ``s`` (the distance to its second-nearest neighbour), so it covers ``s · f / z``
pixels of the image and spans the depths of its neighbours: ``[z, z + e]`` with ``e`` the largest depth
difference to its nearest neighbours (large on a surface seen at a grazing angle, small on one facing
the camera). Each point is splatted over its footprint into a depth buffer, whose cells are sized from
the cloud's density (half the median footprint, at least ``min_cell_px``), as the far end ``z + e`` of
its disc; a point is hidden when its own cell holds a depth nearer than its own by more than
``margin_m``. So a surface sampled as the ingest samples it hides what lies behind it at any point
count, and no surface hides itself. Sampling is farthest-point to N, zero-padded with the kept count
reported when fewer remain.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry import point_neighbours, project_points, visible_mask

MAX_REACH_CELLS = 4
NEIGHBOURS = 4
GRADIENT_SAFETY = 2.0


def _splat_offsets(max_reach: int) -> tuple[np.ndarray, np.ndarray]:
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

    spacing_m: np.ndarray
    neighbours: np.ndarray

    @classmethod
    def of(cls, points: np.ndarray) -> Surfels:
        """Measured on ``points`` (M, 3)."""
        dist, idx = point_neighbours(points, NEIGHBOURS)
        return cls(dist[:, 1], idx)

    def __add__(self, other: Surfels) -> Surfels:
        """The surfels of two clouds concatenated (``other``'s indices shifted past ``self``'s)."""
        return Surfels(
            np.concatenate([self.spacing_m, other.spacing_m]),
            np.concatenate([self.neighbours, other.neighbours + len(self.spacing_m)]),
        )

    def depth_gradient(self, uv: np.ndarray, z: np.ndarray) -> np.ndarray:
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


def footprint_px(spacing_m: np.ndarray, z: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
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
    uv: np.ndarray,
    z: np.ndarray,
    gradient: np.ndarray,
    spacing_m: np.ndarray,
    intrinsics: Intrinsics,
    min_cell_px: float = 1.0,
    margin_m: float = 0.01,
) -> np.ndarray:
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
    points_cam: np.ndarray,
    intrinsics: Intrinsics,
    depth_range_m: tuple[float, float],
    occlusion: str = "none",
    surfels: Surfels | None = None,
    min_cell_px: float = 1.0,
    margin_m: float = 0.01,
) -> np.ndarray:
    """Indices (K,) of the camera-frame points (M, 3) the camera sees (``surfels``: how they sample their
    surfaces, needed by ``zbuffer``; default: measured on these points)."""
    return visible_subsets(
        points_cam[None], intrinsics, depth_range_m, occlusion, surfels, min_cell_px, margin_m
    )[0]


def visible_subsets(
    points_cam: np.ndarray,
    intrinsics: Intrinsics,
    depth_range_m: tuple[float, float],
    occlusion: str = "none",
    surfels: Surfels | None = None,
    min_cell_px: float = 1.0,
    margin_m: float = 0.01,
) -> list[np.ndarray]:
    """Per batch row, the indices of the camera-frame points (B, M, 3) the camera sees; ``surfels`` of
    the M points is shared by the rows (they are rigid motions of one cloud's parts)."""
    zbuffer = occlusion == "zbuffer"
    if zbuffer and surfels is None:
        surfels = Surfels.of(points_cam[0])
    masks = visible_mask(points_cam, intrinsics, depth_range_m)
    out = []
    for b, mask in enumerate(masks):
        idx = np.flatnonzero(mask)
        if zbuffer and idx.size:
            uv, z = project_points(points_cam[b], intrinsics)
            gradient = surfels.depth_gradient(uv, z)[idx]
            seen = zbuffer_mask(
                uv[idx], z[idx], gradient, surfels.spacing_m[idx], intrinsics, min_cell_px, margin_m
            )
            idx = idx[seen]
        out.append(idx)
    return out
