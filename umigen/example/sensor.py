"""A simple, honest model of the L515's aligned depth and colour images, by ray-casting the scene.

Per pixel ``(u, v)`` one ray leaves the camera centre along ``R_base_cam @ [(u-cx)/fx, (v-cy)/fy, 1]``;
with that direction the ray parameter of the hit is the depth ``z`` itself. Then, as the L515 (a lidar)
does:

- range noise: Gaussian along the ray with ``sigma = 0.5 mm + 0.1 % of the range`` (0.8 mm at 0.3 m,
  1.5 mm at 1 m); the measured point stays on its ray, so a recovered point sits within a
  fraction of a millimetre of the true surface (median).
- no return (depth 0): nearer than 0.25 m or farther than 9 m, no surface hit, grazing incidence
  (dropped with probability rising from 0 at cos(incidence) = 0.25 to 1 at 0.10), pixels within one pixel
  of a depth discontinuity (> 3 % jump between 4-neighbours; dropped with probability 0.5) and 0.2 % of
  pixels at random. Mixed ("flying") pixels are not simulated: every return lies on a real surface.
- quantisation to ``DEPTH_SCALE_M`` (0.25 mm) units in a uint16 image.

Colour (uint8 RGB, aligned to depth, no minimum range) is each mesh's albedo under ambient plus
Lambertian light from above; rays that hit nothing see a dark background.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import open3d as o3d
from scipy.ndimage import binary_dilation

from schemas.camera import Intrinsics
from umigen.example import rig

NOISE_BASE_M = 0.0005
NOISE_PER_M = 0.001
EDGE_JUMP_REL = 0.03
EDGE_DROPOUT = 0.5
GRAZING_COS = (0.10, 0.25)
RANDOM_DROPOUT = 0.002
LIGHT_DIR_BASE = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
AMBIENT = 0.35
BACKGROUND_RGB = (38, 38, 42)


@dataclass(frozen=True)
class Frame:
    """One rendered frame: ``depth_units`` (H, W) uint16 (metres = units × ``DEPTH_SCALE_M``, 0 = no
    return) and ``color`` (H, W, 3) uint8 RGB."""

    depth_units: np.ndarray
    color: np.ndarray


@lru_cache(maxsize=4)
def pixel_rays_cam(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Ray directions (H·W, 3) float32 in the camera frame, row-major, scaled so that z = 1, and their
    lengths (H·W,) float32 (both read-only)."""
    u, v = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
    x = (u.reshape(-1) - intrinsics.cx) / intrinsics.fx
    y = (v.reshape(-1) - intrinsics.cy) / intrinsics.fy
    rays = np.stack([x, y, np.ones_like(x)], axis=1)
    lengths = np.linalg.norm(rays, axis=1).astype(np.float32)
    rays = rays.astype(np.float32)
    rays.flags.writeable = lengths.flags.writeable = False
    return rays, lengths


def cast(
    scene: o3d.t.geometry.RaycastingScene, T_base_cam: np.ndarray, rays_cam: np.ndarray
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Cast ``rays_cam`` (N, 3) from the camera at ``T_base_cam`` (4, 4).

    Returns Open3D's hit arrays (``t_hit`` (N,) = depth z since the rays have z = 1 in the camera frame,
    inf where nothing is hit; ``geometry_ids``; ``primitive_normals`` in base) and the ray directions
    ``dirs`` (N, 3) float32 in base.
    """
    rays = np.empty((len(rays_cam), 6), dtype=np.float32)
    rays[:, :3] = T_base_cam[:3, 3]
    np.matmul(rays_cam, T_base_cam[:3, :3].T.astype(np.float32), out=rays[:, 3:])
    hits = scene.cast_rays(o3d.core.Tensor.from_numpy(rays))
    return {key: value.numpy() for key, value in hits.items()}, rays[:, 3:]


def _edge_mask(z: np.ndarray) -> np.ndarray:
    """True at pixels next to a depth jump above ``EDGE_JUMP_REL`` (misses count as far), dilated by one."""
    edge = np.zeros(z.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dv = np.abs(np.diff(z, axis=0)) > EDGE_JUMP_REL * np.minimum(z[1:], z[:-1])
        dh = np.abs(np.diff(z, axis=1)) > EDGE_JUMP_REL * np.minimum(z[:, 1:], z[:, :-1])
    edge[1:] |= dv
    edge[:-1] |= dv
    edge[:, 1:] |= dh
    edge[:, :-1] |= dh
    return binary_dilation(edge, structure=np.ones((3, 3), dtype=bool))


def render(
    scene: o3d.t.geometry.RaycastingScene,
    colors: np.ndarray,
    T_base_cam: np.ndarray,
    intrinsics: Intrinsics,
    rng: np.random.Generator,
) -> Frame:
    """Render one L515 frame of ``scene`` (mesh ``i`` has albedo ``colors[i]``, (M, 3) in [0, 1]) from the
    camera at ``T_base_cam`` (4, 4, base frame); ``rng`` draws the noise and dropouts."""
    H, W = intrinsics.height, intrinsics.width
    # Intrinsics is frozen, so hashable (model_config's frozen=True, which pyright does not read)
    rays_cam, ray_len = pixel_rays_cam(intrinsics)  # pyright: ignore[reportArgumentType]
    hits, dirs = cast(scene, T_base_cam, rays_cam)
    z = hits["t_hit"]
    valid = np.isfinite(z)
    normals = hits["primitive_normals"]
    d_dot_n = np.einsum("ij,ij->i", dirs, normals)

    # Range noise along the ray (sigma grows with range r = z |d|), then the dropout mechanisms.
    r_true = np.where(valid, z * ray_len, 0.0)
    r_meas = r_true + rng.standard_normal(H * W, dtype=np.float32) * (NOISE_BASE_M + NOISE_PER_M * r_true)
    lo, hi = GRAZING_COS
    keep_p = (1.0 - RANDOM_DROPOUT) * np.clip((np.abs(d_dot_n) / ray_len - lo) / (hi - lo), 0.0, 1.0)
    keep_p[_edge_mask(z.reshape(H, W)).reshape(-1)] *= 1.0 - EDGE_DROPOUT
    keep = (
        valid
        & (r_meas >= rig.L515_MIN_RANGE_M)
        & (r_meas <= rig.L515_MAX_RANGE_M)
        & (rng.random(H * W, dtype=np.float32) < keep_p)
    )
    depth = np.where(keep, np.rint(r_meas / ray_len / rig.DEPTH_SCALE_M), 0.0).astype(np.uint16)

    # Lambertian shading with the normal turned towards the camera; misses index the background row.
    lambert = np.clip(np.copysign(normals @ LIGHT_DIR_BASE.astype(np.float32), -d_dot_n), 0.0, 1.0)
    shade = (AMBIENT + (1.0 - AMBIENT) * lambert)[:, None]
    palette = np.vstack([colors, np.zeros((1, 3))]).astype(np.float32) * 255.0
    rgb = palette[np.where(valid, hits["geometry_ids"], len(colors))] * shade
    rgb[~valid] = BACKGROUND_RGB
    return Frame(
        depth_units=depth.reshape(H, W),
        color=np.clip(np.rint(rgb), 0, 255).astype(np.uint8).reshape(H, W, 3),
    )
