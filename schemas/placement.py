"""Where evaluation trials and expert demonstrations put a task's placed object (``umigen.sim.placement``).

A grid file (``umigen eval --placements FILE``), YAML or JSON, lists points of the base frame in metres::

    points:            # the placed object's xy (Lift: the cube; PickPlaceCan: the can; CloseDrawer:
      - [0.0, 0.0]     # the cabinet), each inside the task's region (umigen.sim.spec)
      - [0.12, -0.12]
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from schemas.errors import InputError

XY = tuple[float, float]


class Placement(BaseModel):
    """Trials at ``xy`` (base frame, m), the object put uniformly within ``radius_m`` (x, y) of it."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    xy: XY
    radius_m: XY = (0.0, 0.0)

    @field_validator("xy", "radius_m")
    @classmethod
    def _finite(cls, v: XY) -> XY:
        if not all(math.isfinite(c) for c in v):
            raise ValueError(f"expected finite metres, got {list(v)}")
        return v

    @field_validator("radius_m")
    @classmethod
    def _non_negative(cls, v: XY) -> XY:
        if min(v) < 0:
            raise ValueError(f"expected radii >= 0, got {list(v)}")
        return v

    @property
    def label(self) -> str:
        (x, y), (rx, ry) = self.xy, self.radius_m
        spread = "" if rx == ry == 0 else f" ± {rx:g}" if rx == ry else f" ± ({rx:g}, {ry:g})"
        return f"({x:.3f}, {y:.3f}){spread}"


class PlacementGrid(BaseModel):
    """A grid file's content (module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    points: list[XY] = Field(min_length=1)

    @field_validator("points", mode="before")
    @classmethod
    def _pairs(cls, points: object) -> object:
        for k, xy in enumerate(points if isinstance(points, list) else []):
            if not (isinstance(xy, list) and len(xy) == 2):
                raise ValueError(f"points.{k}: expected [x, y] in metres, got {xy!r}")
        return points


def read_grid(path: Path) -> list[XY]:
    """The points of the grid file ``path``; InputError naming the file and field when malformed."""
    import yaml  # JSON is YAML

    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise InputError(path, "<file>", f"not YAML or JSON: {' '.join(str(err).split())}") from None
    try:
        return PlacementGrid.model_validate(data).points
    except ValidationError as err:
        raise InputError.from_validation(path, err) from None


def parse_points(text: str, flag: str = "--placements") -> list[XY]:
    """``"x,y;x,y"`` as points; InputError naming ``flag`` when malformed."""
    points = []
    for k, part in enumerate(p for p in text.split(";") if p.strip()):
        try:
            x, y = (float(v) for v in part.split(","))
        except ValueError:
            raise InputError(
                "<command line>", flag, f"point {k}: expected x,y in metres, got {part.strip()!r}"
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InputError(
                "<command line>", flag, f"point {k}: expected finite metres, got {part.strip()!r}"
            )
        points.append((x, y))
    if not points:
        raise InputError("<command line>", flag, "expected x,y;x,y;... or a grid file")
    return points
