"""Placements × perturbations → variants, and the rigid motion each variant gives each object.

An object's placement ``[dx, dy, dz, yaw]`` moves it by ``X_o = Trans(c + d) @ Rz(yaw) @ Trans(-c)``,
a rotation about the vertical axis through its first-frame box centre ``c`` followed by the offset.
Perturbation ``q`` of a 3×3 grid shifts every object of the placement by the same xy offset.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.generation import GenerationSpec
from umigen.geometry import compose, rot_z, translation

GRID_3X3 = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 0), (0, 1), (1, -1), (1, 0), (1, 1)]


@dataclasses.dataclass(frozen=True)
class Variant:
    """One generated episode's placement: object name → (dx, dy, dz, yaw)."""

    placement_id: int
    perturbation_id: int
    offsets: dict[str, tuple[float, float, float, float]]


def expand_variants(spec: GenerationSpec, names: list[str] | None = None) -> list[Variant]:
    """Every placement × perturbation of ``spec`` for objects ``names`` (default: the spec's objects)."""
    names = names if names is not None else [o.name for o in spec.objects]
    grid = [(0, 0)] if spec.perturbations.count == 1 else GRID_3X3
    s = spec.perturbations.spacing_m
    out = []
    for pid, placement in enumerate(spec.placements):
        for qid, (gx, gy) in enumerate(grid):
            offsets = {}
            for name in names:
                d = [*placement.get(name, [0.0, 0.0, 0.0]), 0.0]
                offsets[name] = (d[0] + gx * s, d[1] + gy * s, d[2], d[3])
            out.append(Variant(pid, qid, offsets))
    return out


def object_motion(offset: tuple[float, float, float, float], centre: np.ndarray) -> np.ndarray:
    """``X_o`` (4, 4): yaw about the vertical axis through ``centre`` (3,), then translation."""
    c = np.array([centre[0], centre[1], 0.0])
    return compose(compose(translation(c + np.asarray(offset[:3])), rot_z(offset[3])), translation(-c))
