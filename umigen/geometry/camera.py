"""Pinhole deprojection and projection in the OpenCV camera frame (x right, y down, z forward).

Pixel ``(u, v)`` is the column/row index; its centre sits at integer coordinates, as in librealsense
and Open3D, so ``x = (u - cx) z / fx``.
"""

from __future__ import annotations

import numpy as np

from schemas.arrays import BoolArray, F32Array, F64Array, FloatArray, I64Array
from schemas.camera import Intrinsics


def deproject_depth(
    depth_m: FloatArray, intrinsics: Intrinsics, depth_range_m: tuple[float, float] = (0.0, np.inf)
) -> tuple[F32Array, I64Array]:
    """Points in the camera frame from a metric depth image.

    Args:
        depth_m: (H, W) float depth in metres; 0 or NaN means no return.
        intrinsics: the camera that took it (its size must match the image).
        depth_range_m: keep ``near <= z <= far``.

    Returns:
        ``(points_cam (M, 3) float32, pixel_index (M,) int64)`` where ``pixel_index = v * W + u``.
    """
    H, W = depth_m.shape
    if (intrinsics.width, intrinsics.height) != (W, H):
        raise ValueError(f"depth image is {W}x{H} but intrinsics say {intrinsics.width}x{intrinsics.height}")
    near, far = depth_range_m
    flat = depth_m.reshape(-1)
    idx = np.flatnonzero((flat >= near) & (flat <= far) & (flat > 0))
    z = flat[idx].astype(np.float32)
    u = (idx % W).astype(np.float32)
    v = (idx // W).astype(np.float32)
    x = (u - np.float32(intrinsics.cx)) * z / np.float32(intrinsics.fx)
    y = (v - np.float32(intrinsics.cy)) * z / np.float32(intrinsics.fy)
    return np.stack([x, y, z], axis=1), idx


def project_points(points_cam: FloatArray, intrinsics: Intrinsics) -> tuple[F64Array, FloatArray]:
    """Pixel coordinates ``uv (..., 2)`` and depth ``z (...)`` of points ``(..., 3)`` in the camera frame.

    Points with ``z <= 0`` get ``uv = NaN``.
    """
    p = np.asarray(points_cam)
    z = p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = np.where(z > 0, 1.0 / z, np.nan)
    u = intrinsics.fx * p[..., 0] * inv_z + intrinsics.cx
    v = intrinsics.fy * p[..., 1] * inv_z + intrinsics.cy
    return np.stack([u, v], axis=-1), z


def visible_mask(
    points_cam: FloatArray, intrinsics: Intrinsics, depth_range_m: tuple[float, float]
) -> BoolArray:
    """True where a camera-frame point ``(..., 3)`` is in front of the camera, projects inside
    ``[0, W) × [0, H)`` and has depth in ``[near, far]`` (the paper's eq. for VAO)."""
    p = np.asarray(points_cam)
    z = p[..., 2]
    near, far = depth_range_m
    seen = (z > 0) & (z >= near) & (z <= far)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = 1.0 / z  # where z <= 0 the point is refused above, whatever its pixel
        for axis, f, c, size in (
            (0, intrinsics.fx, intrinsics.cx, intrinsics.width),
            (1, intrinsics.fy, intrinsics.cy, intrinsics.height),
        ):
            pixel = f * p[..., axis]  # the pixel coordinate as project_points computes it, in place
            pixel *= inv_z
            pixel += c
            seen &= pixel >= 0
            seen &= pixel < size
    return seen
