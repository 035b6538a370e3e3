"""Rendering a simulator camera into metric depth, and depth into point clouds.

Frames: ``cam`` is the OpenCV optical frame (x right, y down, z forward). MuJoCo cameras look along their
-z with y up, so ``T_base_cam = T_base_mjcam @ diag(1, -1, -1, 1)`` (robosuite's
``get_camera_extrinsic_matrix`` applies exactly this correction). robosuite/MuJoCo images come bottom row
first: they are flipped to top row first before the intrinsics are applied.

Intrinsics: MuJoCo's principal point is the image centre in continuous pixel coordinates (``W / 2``);
``umigen.geometry.camera`` puts pixel centres at integers, so ``cx = (W - 1) / 2`` (robosuite's
``get_camera_intrinsic_matrix`` says ``W / 2``, half a pixel off in that convention).

A cloud is cropped to the task's workspace box (base frame), then reduced to ``n`` points by farthest
point sampling. The gripper's fingers, which every wrist frame sees in the same place, are kept like any
other point (the workspace box contains the gripper throughout the tasks).

A camera's *view* (``view_cloud_cam``) is what the camera itself returns, for policies that read the
camera frame (iDP3): every pixel with depth inside ``DEPTH_RANGE_M``, with no workspace crop (so it needs
no ``T_base_cam`` and keeps the table), reduced to ``n`` points by a uniform random choice of pixels.
Choosing pixels at random keeps the image's point density, so a policy's own depth clip, voxel grid and
sampling afterwards act on the view as they would on the full image.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry.camera import deproject_depth
from umigen.geometry.sampling import farthest_point_indices
from umigen.geometry.transforms import apply
from umigen.sim.spec import DEPTH_RANGE_M

_MJ_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraFrame:
    """One rendered view: ``rgb`` (H, W, 3) uint8 and ``depth_m`` (H, W) float32, both top row first;
    ``T_base_cam`` (4, 4) in the OpenCV convention; the camera's ``intrinsics``."""

    rgb: np.ndarray
    depth_m: np.ndarray
    T_base_cam: np.ndarray
    intrinsics: Intrinsics


@dataclass(frozen=True)
class Cloud:
    """``n`` sampled points: ``base`` (n, 6) xyz (base frame) + rgb 0–255, ``cam`` (n, 6) the same points
    in the camera frame, both float32; the first ``count`` rows are distinct samples and any rest repeats
    them (repeats leave a max-pooled point encoder's features unchanged)."""

    base: np.ndarray
    cam: np.ndarray
    count: int


def camera_intrinsics(sim: Any, camera: str, size: int) -> Intrinsics:
    """Intrinsics of ``camera`` rendered at ``size`` × ``size`` pixels (square pixels, ``fovy`` given)."""
    fovy = float(sim.model.cam_fovy[sim.model.camera_name2id(camera)])
    f = 0.5 * size / np.tan(np.deg2rad(fovy) / 2)
    return Intrinsics(width=size, height=size, fx=f, fy=f, cx=(size - 1) / 2, cy=(size - 1) / 2)


def camera_pose(sim: Any, camera: str) -> np.ndarray:
    """``T_base_cam`` (4, 4) of ``camera`` in the OpenCV convention."""
    cam = sim.model.camera_name2id(camera)
    T = np.eye(4)
    T[:3, :3] = sim.data.cam_xmat[cam].reshape(3, 3)
    T[:3, 3] = sim.data.cam_xpos[cam]
    return T @ _MJ_TO_CV


def clip_planes(sim: Any) -> tuple[float, float]:
    """The renderer's near and far clip distances (m)."""
    extent = float(sim.model.stat.extent)
    return float(sim.model.vis.map.znear) * extent, float(sim.model.vis.map.zfar) * extent


def check_depth(depth_m: np.ndarray, near: float, far: float, camera: str) -> None:
    """Raise RuntimeError unless a depth image is sane: finite, inside [near, far], not all equal."""
    if not np.all(np.isfinite(depth_m)):
        raise RuntimeError(f"{camera}: depth holds NaN or infinite values")
    lo, hi = float(depth_m.min()), float(depth_m.max())
    if lo < near * (1 - 1e-3) or hi > far * (1 + 1e-3):
        raise RuntimeError(f"{camera}: depth range [{lo:.4g}, {hi:.4g}] m leaves [{near:.4g}, {far:.4g}] m")
    if hi - lo < 1e-6:
        raise RuntimeError(f"{camera}: every depth value equals {lo:.6g} m (corrupted render?)")


_HIDDEN_GROUP = 5
"""A geom group MuJoCo's renderer leaves out by default."""


def outside_view(sim: Any, camera: str, size: int) -> np.ndarray:
    """Indices of the geoms whose bounding spheres lie wholly outside ``camera``'s view frustum.

    The CPU renderer's cost is vertex work on every mesh it is handed, and MuJoCo does no culling, so
    leaving these out speeds up a wrist view (most of the arm is behind it) without changing a pixel.
    """
    model, data = sim.model, sim.data
    T = camera_pose(sim, camera)
    p = (data.geom_xpos - T[:3, 3]) @ T[:3, :3]  # geom centres in the camera frame, (G, 3)
    radius = model.geom_rbound
    half = np.arctan(0.5 * size / camera_intrinsics(sim, camera, size).fx)  # half field of view
    c, s = np.cos(half), np.sin(half)
    # inward normals of the four side planes of a square frustum through the optical centre
    normals = np.array([[c, 0.0, s], [-c, 0.0, s], [0.0, c, s], [0.0, -c, s]])
    outside = np.any(p @ normals.T < -radius[:, None], axis=1) | (p[:, 2] < -radius)
    return np.flatnonzero(outside & (radius > 0))  # radius 0: planes, never culled


def render(sim: Any, camera: str, size: int) -> CameraFrame:
    """Render ``camera`` at ``size`` × ``size``: colour and metric depth, checked for sanity."""
    hidden = outside_view(sim, camera, size)
    groups = sim.model.geom_group[hidden].copy()
    sim.model.geom_group[hidden] = _HIDDEN_GROUP
    try:
        rgb, depth = sim.render(width=size, height=size, camera_name=camera, depth=True)
    finally:
        sim.model.geom_group[hidden] = groups
    near, far = clip_planes(sim)
    # robosuite.utils.camera_utils.get_real_depth_map, without importing that module's heavy dependencies
    depth_m = (near / (1.0 - depth[::-1] * (1.0 - near / far))).astype(np.float32)
    check_depth(depth_m, near, far, camera)
    return CameraFrame(
        rgb=np.ascontiguousarray(rgb[::-1]),
        depth_m=depth_m,
        T_base_cam=camera_pose(sim, camera),
        intrinsics=camera_intrinsics(sim, camera, size),
    )


def frame_points(frame: CameraFrame, workspace: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pixel's point inside ``workspace`` ((2, 3) min/max, base frame).

    Returns ``(base (M, 6), cam (M, 3))``: xyz in the base frame + rgb, and xyz in the camera frame.
    """
    cam, pixel = deproject_depth(frame.depth_m, frame.intrinsics, DEPTH_RANGE_M)
    base = apply(frame.T_base_cam, cam.astype(np.float64)).astype(np.float32)
    keep = np.all((base >= workspace[0]) & (base <= workspace[1]), axis=1)
    rgb = frame.rgb.reshape(-1, 3)[pixel[keep]].astype(np.float32)
    return np.concatenate([base[keep], rgb], axis=1), cam[keep]


def sample_cloud(base: np.ndarray, cam: np.ndarray, n: int) -> Cloud:
    """Farthest-point sample ``n`` of the points ``base`` (M, 6) / ``cam`` (M, 3) (see ``Cloud``)."""
    if len(base) == 0:
        zeros = np.zeros((n, 6), dtype=np.float32)
        return Cloud(base=zeros, cam=zeros.copy(), count=0)
    idx = farthest_point_indices(base[:, :3], n)
    count = len(idx)
    idx = idx[np.arange(n) % count]
    cam6 = np.concatenate([cam[idx], base[idx, 3:]], axis=1).astype(np.float32)
    return Cloud(base=base[idx].astype(np.float32), cam=cam6, count=count)


def view_cloud(frame: CameraFrame, workspace: np.ndarray, n: int) -> Cloud:
    """The ``n``-point cloud of one rendered view, cropped to ``workspace``."""
    base, cam = frame_points(frame, workspace)
    return sample_cloud(base, cam, n)


def view_cloud_cam(frame: CameraFrame, n: int, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """The camera's view: ``(cloud (n, 6) float32 xyz camera frame + rgb 0–255, count)``, ``n`` pixels
    drawn by ``rng`` without replacement from every pixel inside ``DEPTH_RANGE_M`` (all of them, in
    image order, when there are fewer); rows past ``count`` repeat the first ones."""
    cam, pixel = deproject_depth(frame.depth_m, frame.intrinsics, DEPTH_RANGE_M)
    if len(cam) == 0:
        return np.zeros((n, 6), dtype=np.float32), 0
    pick = np.sort(rng.choice(len(cam), n, replace=False)) if len(cam) > n else np.arange(len(cam))
    count = len(pick)
    pick = pick[np.arange(n) % count]
    rgb = frame.rgb.reshape(-1, 3)[pixel[pick]].astype(np.float32)
    return np.concatenate([cam[pick], rgb], axis=1), count
