"""The 6-D rotation representation used for policy actions (Zhou et al. 2019, as in pytorch3d).

``rot6d`` is the first two ROWS of the rotation matrix, flattened: ``R[..., :2, :].reshape(..., 6)``.
"""

from __future__ import annotations

import numpy as np

from schemas.arrays import F64Array, FloatArray


def matrix_to_rot6d(R: FloatArray) -> FloatArray:
    """``(..., 3, 3)`` rotations to ``(..., 6)``."""
    rows = np.asarray(R)[..., :2, :]
    return rows.reshape(*rows.shape[:-2], 6)


def rot6d_to_matrix(d6: FloatArray) -> F64Array:
    """``(..., 6)`` to ``(..., 3, 3)`` by Gram–Schmidt; any two non-parallel rows give a rotation."""
    d6 = np.asarray(d6, dtype=np.float64)
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = a2 / np.linalg.norm(a2, axis=-1, keepdims=True)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-2)
