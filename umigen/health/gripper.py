"""Depth holes near the gripper: the share of no-return pixels where the tool centre point images.

The TCP sits at ``p_cam = T_cam_ee @ 0`` (fixed on the device); a ball of ``radius_m`` around it covers a
disc of ``fx · radius / z`` pixels around its projection. The object in the fingers and the fingertips
lie there, and a depth camera too close (an L515 under 0.25 m) or a dark, shiny object returns nothing.
"""

from __future__ import annotations

import numpy as np

from schemas.camera import Intrinsics


def tcp_disc(intrinsics: Intrinsics, p_cam: np.ndarray, radius_m: float) -> np.ndarray | None:
    """Boolean mask (H, W) of the pixels of the ball around ``p_cam`` (3,), or None when it is not in
    front of the camera or images outside the frame."""
    if p_cam[2] <= 0:
        return None
    u = intrinsics.fx * p_cam[0] / p_cam[2] + intrinsics.cx
    v = intrinsics.fy * p_cam[1] / p_cam[2] + intrinsics.cy
    r = intrinsics.fx * radius_m / p_cam[2]
    uu, vv = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
    mask = (uu - u) ** 2 + (vv - v) ** 2 <= r * r
    return mask if mask.any() else None


def hole_fraction(depth_m: np.ndarray, disc: np.ndarray) -> float:
    """Share of the disc's pixels without a return (depth 0)."""
    return float(np.mean(depth_m[disc] <= 0))
