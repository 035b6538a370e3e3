"""Pinhole camera intrinsics (pixels), as written in a session manifest or a generation spec."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from schemas.arrays import F64Array
from schemas.bounds import MAX_FOCAL_PX, MAX_IMAGE_PX


class Intrinsics(BaseModel):
    """A pinhole camera: image size and the projection ``u = fx x/z + cx``, ``v = fy y/z + cy``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    width: int = Field(gt=0, le=MAX_IMAGE_PX)
    height: int = Field(gt=0, le=MAX_IMAGE_PX)
    fx: float = Field(gt=0, le=MAX_FOCAL_PX, allow_inf_nan=False)
    fy: float = Field(gt=0, le=MAX_FOCAL_PX, allow_inf_nan=False)
    cx: float = Field(ge=-MAX_IMAGE_PX, le=2 * MAX_IMAGE_PX, allow_inf_nan=False)
    cy: float = Field(ge=-MAX_IMAGE_PX, le=2 * MAX_IMAGE_PX, allow_inf_nan=False)

    def K(self) -> F64Array:
        """The (3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def strided(self, stride: int) -> Intrinsics:
        """Intrinsics of the image of every ``stride``-th pixel of each row and column (``image[::s, ::s]``:
        pixel ``(u, v)`` there is pixel ``(s u, s v)`` here)."""
        return Intrinsics(
            width=len(range(0, self.width, stride)),
            height=len(range(0, self.height, stride)),
            fx=self.fx / stride,
            fy=self.fy / stride,
            cx=self.cx / stride,
            cy=self.cy / stride,
        )

    def scaled(self, factor: float) -> Intrinsics:
        """Intrinsics of the same camera with the image resized by ``factor``."""
        return Intrinsics(
            width=round(self.width * factor),
            height=round(self.height * factor),
            fx=self.fx * factor,
            fy=self.fy * factor,
            cx=(self.cx + 0.5) * factor - 0.5,
            cy=(self.cy + 0.5) * factor - 0.5,
        )
