"""A virtual pinhole camera looking at the scene, and point splatting with a depth test.

The view camera uses the OpenCV convention (x right, y down, z forward), like the depth camera:
``p_view = T_view_base @ p_base``, pixel ``u = f x / z + w/2``, ``v = f y / z + h/2``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from umigen.geometry import apply


@dataclasses.dataclass(frozen=True)
class View:
    """A view camera: ``T_view_base`` (4, 4), focal length ``focal_px``, image ``width`` × ``height``."""

    T_view_base: np.ndarray
    focal_px: float
    width: int
    height: int

    def project(self, p_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (M, 2) float and depth (M,) of base-frame points (M, 3)."""
        p = apply(self.T_view_base, np.asarray(p_base, dtype=np.float64))
        z = p[:, 2]
        safe = np.where(z > 1e-6, z, np.nan)
        uv = np.stack(
            [
                self.focal_px * p[:, 0] / safe + self.width / 2,
                self.focal_px * p[:, 1] / safe + self.height / 2,
            ],
            axis=1,
        )
        return uv, z


Z_UP = np.array([0.0, 0.0, 1.0])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = Z_UP) -> np.ndarray:
    """``T_view_base`` (4, 4) of a camera at ``eye`` looking at ``target`` with ``up`` up the image."""
    forward = target - eye
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, up)
    right = right / np.linalg.norm(right)
    down = np.cross(forward, right)
    R_view_base = np.stack([right, down, forward])
    T = np.eye(4)
    T[:3, :3] = R_view_base
    T[:3, 3] = -R_view_base @ eye
    return T


def fitted_view(
    p_base: np.ndarray, width: int, height: int, azimuth_deg: float = -150.0, elevation_deg: float = 35.0
) -> View:
    """A view from ``azimuth``/``elevation`` (degrees, about the base z axis) at the points' centre that
    fits the central 98 % of the points (M, 3) into 90 % of the image."""
    lo, hi = np.percentile(p_base, 1, axis=0), np.percentile(p_base, 99, axis=0)
    target = (lo + hi) / 2
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    radius = max(float(np.linalg.norm(hi - lo)), 1e-3)
    T = look_at(target + 2.0 * radius * direction, target)
    p = apply(T, p_base[(p_base >= lo).all(axis=1) & (p_base <= hi).all(axis=1)])
    p = p[p[:, 2] > 1e-6]
    spread = np.abs(p[:, :2] / p[:, 2:3]).max(axis=0) if len(p) else np.array([1.0, 1.0])
    focal = 0.47 * min(width / max(spread[0], 1e-6), height / max(spread[1], 1e-6))
    return View(T, focal, width, height)


def splat(
    image: np.ndarray, view: View, p_base: np.ndarray, colours: np.ndarray, radius_px: int = 1
) -> np.ndarray:
    """Draw points (M, 3) with colours (M, 3) uint8 into ``image`` (H, W, 3) uint8 as squares of side
    ``2 radius + 1``, nearest point on top; returns ``image``."""
    if len(p_base) == 0:
        return image
    uv, z = view.project(p_base)
    ok = np.isfinite(uv).all(axis=1)
    uv, z, colours = uv[ok], z[ok], colours[ok]
    offsets = np.arange(-radius_px, radius_px + 1)
    du, dv = (a.reshape(-1) for a in np.meshgrid(offsets, offsets))
    u = (np.round(uv[:, 0])[:, None] + du[None]).reshape(-1).astype(np.int64)
    v = (np.round(uv[:, 1])[:, None] + dv[None]).reshape(-1).astype(np.int64)
    depth = np.repeat(z, len(du))
    colour = np.repeat(colours, len(du), axis=0)
    inside = (u >= 0) & (u < view.width) & (v >= 0) & (v < view.height)
    pixel = v[inside] * view.width + u[inside]
    order = np.lexsort((depth[inside], pixel))  # by pixel, nearest first
    pixel, first = np.unique(pixel[order], return_index=True)
    flat = image.reshape(-1, 3)
    flat[pixel] = colour[inside][order][first]
    return image
