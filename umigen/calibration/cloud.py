"""One depth frame → a fixed-size cloud in the camera frame: deproject, thin, farthest-point sample.

Thinning works on the pixel grid first: where one pixel's footprint at the nearest kept depth is far
below the voxel size, every ``stride``-th pixel already holds a point in each voxel, so deprojecting
all pixels would only feed the voxel grid duplicates. The stride keeps the footprint of a stride cell
at the near range under half a voxel.
"""

from __future__ import annotations

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry import deproject_depth, sample_points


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
    valid = depth_m[(depth_m >= depth_range_m[0]) & (depth_m <= depth_range_m[1])]
    near = float(valid.min()) if valid.size else depth_range_m[0]
    s = pixel_stride(intrinsics, near, voxel_m)
    if s > 1:
        sub = Intrinsics(
            width=len(range(0, intrinsics.width, s)),
            height=len(range(0, intrinsics.height, s)),
            fx=intrinsics.fx / s,
            fy=intrinsics.fy / s,
            cx=intrinsics.cx / s,
            cy=intrinsics.cy / s,
        )
        depth_m = depth_m[::s, ::s]
        color = color[::s, ::s] if color is not None else None
        intrinsics = sub
    xyz, pix = deproject_depth(depth_m, intrinsics, depth_range_m)
    rgb = color.reshape(-1, 3)[pix].astype(np.float32) if color is not None else np.zeros_like(xyz)
    return sample_points(np.concatenate([xyz, rgb], axis=1), points, voxel_m)
