"""Batched SE(3) operations on 4×4 float64 matrices, in the ``T_a_b`` convention of DESIGN.md §3.

Every function accepts a single transform ``(4, 4)`` or a batch ``(..., 4, 4)``; batches broadcast.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from schemas.arrays import F64Array, FloatArray


def compose(T_a_b: F64Array, T_b_c: F64Array) -> F64Array:
    """``T_a_c = T_a_b @ T_b_c``; shapes ``(..., 4, 4)`` broadcast."""
    return np.matmul(T_a_b, T_b_c)


def invert(T_a_b: FloatArray) -> F64Array:
    """``T_b_a`` from ``T_a_b`` (``(..., 4, 4)``), using ``R^T`` rather than a general inverse."""
    T_a_b = np.asarray(T_a_b, dtype=np.float64)
    R_t = np.swapaxes(T_a_b[..., :3, :3], -1, -2)
    out = np.zeros_like(T_a_b)
    out[..., :3, :3] = R_t
    # numpy 1.26's einsum stub leaves a parameter untyped (here and in ``rotate``)
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", R_t, T_a_b[..., :3, 3])  # pyright: ignore[reportUnknownMemberType]
    out[..., 3, 3] = 1.0
    return out


def apply(T_a_b: FloatArray, p_b: FloatArray) -> F64Array:
    """``p_a = T_a_b @ p_b`` for points ``p_b`` of shape ``(..., N, 3)`` and ``T_a_b`` of ``(..., 4, 4)``."""
    T_a_b = np.asarray(T_a_b)
    return rotate(T_a_b, p_b) + T_a_b[..., None, :3, 3]


def rotate(T_a_b: FloatArray, v_b: FloatArray) -> F64Array:
    """``v_a = R_a_b v_b``: directions (displacements) ``v_b`` of shape ``(..., N, 3)`` seen in frame
    ``a``, for ``T_a_b`` of ``(..., 4, 4)`` (its translation does not move a direction)."""
    R = np.asarray(T_a_b)[..., :3, :3]
    if np.ndim(v_b) >= 2 and np.shape(v_b)[-2] == 1:  # a rotation per direction: einsum beats 1×3 products
        return np.einsum("...ij,...j->...i", R[..., None, :, :], v_b)  # pyright: ignore[reportUnknownMemberType]
    # one rotation for many directions: v @ R^T as one matrix product, several times faster
    return np.matmul(v_b, np.swapaxes(R, -1, -2))


def translation(xyz: FloatArray) -> F64Array:
    """Pure translations ``(..., 4, 4)`` from offsets ``(..., 3)``."""
    xyz = np.asarray(xyz, dtype=np.float64)
    out = np.broadcast_to(np.eye(4), (*xyz.shape[:-1], 4, 4)).copy()
    out[..., :3, 3] = xyz
    return out


def rot_z(yaw: FloatArray | float) -> F64Array:
    """Rotations about +z by ``yaw`` radians, shape ``(..., 4, 4)`` for ``yaw`` of shape ``(...)``."""
    yaw = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.broadcast_to(np.eye(4), (*yaw.shape, 4, 4)).copy()
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    return out


def pose7_to_matrix(pose: FloatArray) -> F64Array:
    """``(..., 7)`` xyz + qxyzw (scipy order) to ``(..., 4, 4)`` float64."""
    pose = np.asarray(pose, dtype=np.float64)
    lead = pose.shape[:-1]
    flat = pose.reshape(-1, 7)
    out = np.zeros((flat.shape[0], 4, 4))
    out[:, :3, :3] = Rotation.from_quat(flat[:, 3:]).as_matrix()
    out[:, :3, 3] = flat[:, :3]
    out[:, 3, 3] = 1.0
    return out.reshape(*lead, 4, 4)


def matrix_to_pose7(T: FloatArray) -> F64Array:
    """``(..., 4, 4)`` to ``(..., 7)`` xyz + qxyzw, with ``qw >= 0`` (a canonical sign)."""
    matrices = np.asarray(T, dtype=np.float64)
    lead = matrices.shape[:-2]
    flat = matrices.reshape(-1, 4, 4)
    quat = Rotation.from_matrix(flat[:, :3, :3]).as_quat()
    quat *= np.where(quat[:, 3:] < 0, -1.0, 1.0)
    return np.concatenate([flat[:, :3, 3], quat], axis=1).reshape(*lead, 7)


def interpolate_poses(t_query: FloatArray, t_known: FloatArray, T_known: FloatArray) -> F64Array:
    """Poses at times ``t_query`` (Q,) from a stream ``T_known`` (K, 4, 4) stamped ``t_known`` (K,).

    Translation is interpolated linearly, rotation by slerp. ``t_known`` must be strictly increasing and
    every query must lie inside ``[t_known[0], t_known[-1]]``: extrapolation is refused (ValueError).
    """
    t_query = np.asarray(t_query, dtype=np.float64)
    t_known = np.asarray(t_known, dtype=np.float64)
    if t_known.ndim != 1 or len(t_known) < 2:
        raise ValueError("need at least two known poses to interpolate")
    if np.any(np.diff(t_known) <= 0):
        raise ValueError("pose timestamps must be strictly increasing")
    if t_query.size and (t_query.min() < t_known[0] or t_query.max() > t_known[-1]):
        raise ValueError(
            f"query times [{t_query.min():.6f}, {t_query.max():.6f}] s fall outside the pose stream "
            f"[{t_known[0]:.6f}, {t_known[-1]:.6f}] s"
        )
    slerp = Slerp(t_known, Rotation.from_matrix(T_known[:, :3, :3]))
    out = np.zeros((len(t_query), 4, 4))
    out[:, :3, :3] = slerp(t_query).as_matrix()
    for axis in range(3):
        out[:, axis, 3] = np.interp(t_query, t_known, T_known[:, axis, 3])
    out[:, 3, 3] = 1.0
    return out
