"""A rigid transform ``T_a_b`` (4×4, float64) validated as an element of SE(3).

``T_a_b`` maps points in frame ``b`` to frame ``a``: ``p_a = T_a_b @ p_b``.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from schemas.arrays import F64Array, FloatArray
from schemas.bounds import check_translation

ROTATION_TOLERANCE = 1e-6

Row = Annotated[list[float], Field(min_length=4, max_length=4)]


def check_rigid(matrix: FloatArray, tol: float = ROTATION_TOLERANCE) -> F64Array:
    """Return ``matrix`` as a (4, 4) float64 array, or raise ValueError saying why it is not in SE(3)
    (or its translation is past ``schemas.bounds.MAX_TRANSLATION_M``)."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"must be 4x4, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("holds NaN or infinite values")
    check_translation(m[:3, 3], "translation")
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=tol):
        raise ValueError(f"last row must be [0, 0, 0, 1], got {m[3].tolist()}")
    r = m[:3, :3]
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    if err > tol:
        raise ValueError(f"rotation is not orthonormal (max |R^T R - I| = {err:.3g} > {tol:g})")
    if np.linalg.det(r) < 0:
        raise ValueError("rotation has determinant -1 (a reflection)")
    return m


class Transform(BaseModel):
    """A 4×4 homogeneous rigid transform, stored as a list of 4 rows."""

    model_config = ConfigDict(frozen=True)

    matrix: Annotated[list[Row], Field(min_length=4, max_length=4)]

    @field_validator("matrix")
    @classmethod
    def _rigid(cls, value: list[list[float]]) -> list[list[float]]:
        return check_rigid(np.asarray(value)).tolist()

    @classmethod
    def from_array(cls, matrix: FloatArray) -> Transform:
        return cls(matrix=np.asarray(matrix, dtype=np.float64).tolist())

    @classmethod
    def identity(cls) -> Transform:
        return cls.from_array(np.eye(4))

    def as_array(self) -> F64Array:
        """The (4, 4) float64 matrix."""
        return np.asarray(self.matrix, dtype=np.float64)
