"""One depth frame → a fixed-size cloud in the camera frame: deproject, thin, farthest-point sample.

Thinning works on the pixel grid first: where one pixel's footprint at the nearest kept depth is far
below the voxel size, every ``stride``-th pixel already holds a point in each voxel, so deprojecting
all pixels would only feed the voxel grid duplicates. The stride keeps the footprint of a stride cell
at the near range under half a voxel. When the voxel grid still leaves more than twice the wanted
points, the voxel grows once (by the square root of the excess, as surface points scale with 1/v²) so
that about ``THIN_TARGET`` × the wanted count reach farthest-point sampling, which dominates the cost.
"""

from __future__ import annotations

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry import deproject_depth, farthest_point_indices, voxel_downsample_indices

THIN_TARGET = 1.5


def pixel_stride(intrinsics: Intrinsics, near_m: float, voxel_m: float) -> int:
    """Largest stride whose cell at depth ``near_m`` spans at most half a voxel (at least 1)."""
    if voxel_m <= 0:
        return 1
    footprint = max(near_m, 1e-3) / max(intrinsics.fx, intrinsics.fy)
    return max(1, int(0.5 * voxel_m / footprint))


def frame_cloud(
    depth_m: np.ndarray,
    color: np.ndarray | None,
    intrinsics: Intrinsics,
    depth_range_m: tuple[float, float],
    points: int,
    voxel_m: float,
) -> tuple[np.ndarray, int]:
    """``(cloud (points, 6) float32 xyz_cam + rgb, count)`` from depth (H, W) metres and rgb (H, W, 3)."""
    in_range = (depth_m >= depth_range_m[0]) & (depth_m <= depth_range_m[1]) & (depth_m > 0)  # 0: no return
    valid = depth_m[in_range]
    near = float(valid.min()) if valid.size else depth_range_m[0]
    s = pixel_stride(intrinsics, near, voxel_m)
    if s > 1:
        depth_m = depth_m[::s, ::s]
        color = color[::s, ::s] if color is not None else None
        intrinsics = intrinsics.strided(s)
    xyz, pix = deproject_depth(depth_m, intrinsics, depth_range_m)
    rgb = color.reshape(-1, 3)[pix].astype(np.float32) if color is not None else np.zeros_like(xyz)
    keep = voxel_downsample_indices(xyz, voxel_m) if voxel_m > 0 else np.arange(len(xyz))
    if len(keep) > 2 * points:
        grown = voxel_m * np.sqrt(len(keep) / (THIN_TARGET * points))
        coarser = voxel_downsample_indices(xyz, grown)
        keep = coarser if len(coarser) >= points else keep
    if len(keep) < points:
        keep = np.arange(len(xyz))
    chosen = keep[farthest_point_indices(xyz[keep], points)]
    out = np.zeros((points, 6), dtype=np.float32)
    out[: len(chosen), :3] = xyz[chosen]
    out[: len(chosen), 3:] = rgb[chosen]
    return out, len(chosen)
