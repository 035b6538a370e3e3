"""Placements × perturbations → variants, and the rigid motion each variant gives each object.

An object's placement is an offset ``[dx, dy, dz(, yaw)]`` from where it rests in a source, or an
absolute spot ``{at: [x, y(, z(, yaw))]}`` of its box centre in the base frame, converted per source into
the offset that takes it there. Either moves it by ``X_o = Trans(c + d) @ Rz(yaw) @ Trans(-c)``, a
rotation about the vertical axis through its first-frame box centre ``c`` followed by the offset.
Perturbation ``q`` of a 3×3 grid shifts the perturbed objects a placement names (``perturbations.objects``,
default: the manipulated ones) by the same xy offset; every other object stays where its placement puts
it, and an object a placement does not name stays exactly where it rests.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.annotation import Annotation, ObjectLabel
from schemas.arrays import F64Array
from schemas.generation import AbsolutePlacement, GenerationSpec, Placement
from umigen.geometry import compose, rot_z, translation

GRID_3X3 = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 0), (0, 1), (1, -1), (1, 0), (1, 1)]

Offset = tuple[float, float, float, float]
"""An object's move in one generated episode: ``(dx, dy, dz, yaw_rad)``."""


@dataclasses.dataclass(frozen=True)
class Variant:
    """One generated episode's placement: placement ``placement_id`` of the spec, shifted by the grid
    offset ``shift_m`` (dx, dy) of perturbation ``perturbation_id``."""

    placement_id: int
    perturbation_id: int
    shift_m: tuple[float, float]


def expand_variants(spec: GenerationSpec) -> list[Variant]:
    """Every placement × perturbation of ``spec``."""
    grid = [(0, 0)] if spec.perturbations.count == 1 else GRID_3X3
    s = spec.perturbations.spacing_m
    return [
        Variant(pid, qid, (gx * s, gy * s))
        for pid in range(len(spec.placements))
        for qid, (gx, gy) in enumerate(grid)
    ]


def perturbed_objects(spec: GenerationSpec, ann: Annotation) -> set[str]:
    """The objects the perturbation grid moves: ``perturbations.objects``, default the manipulated."""
    if spec.perturbations.objects is not None:
        return set(spec.perturbations.objects)
    return {o.name for o in ann.objects if o.role == "manipulated"}


def box_centre(obj: ObjectLabel) -> F64Array:
    """(3,) the centre of the object's first-frame box."""
    return (np.asarray(obj.box.min, dtype=np.float64) + np.asarray(obj.box.max, dtype=np.float64)) / 2


def placement_offset(placement: Placement, obj: ObjectLabel) -> Offset:
    """The offset that ``placement`` gives ``obj`` in a source where it rests as ``obj`` says. Raises
    ``ValueError`` for an absolute yaw of an object whose source yaw is unknown."""
    if not isinstance(placement, AbsolutePlacement):
        d = [*placement, 0.0]
        return (d[0], d[1], d[2], d[3])
    at, c = placement.at, box_centre(obj)
    dz = at[2] - c[2] if len(at) >= 3 else 0.0
    yaw = 0.0
    if len(at) == 4:
        if obj.yaw_rad is None:
            raise ValueError(
                f"an absolute yaw of {obj.name!r} needs its yaw in the source (objects[].yaw_rad)"
            )
        yaw = at[3] - obj.yaw_rad
    return (at[0] - c[0], at[1] - c[1], dz, yaw)


def object_offsets(spec: GenerationSpec, variant: Variant, ann: Annotation) -> dict[str, Offset]:
    """Object name → its offset in ``variant`` for the source annotated ``ann`` (module docstring)."""
    placement = spec.placements[variant.placement_id]
    grid = perturbed_objects(spec, ann)
    out: dict[str, Offset] = {}
    for obj in ann.objects:
        if obj.name not in placement:
            out[obj.name] = (0.0, 0.0, 0.0, 0.0)
            continue
        dx, dy, dz, yaw = placement_offset(placement[obj.name], obj)
        if obj.name in grid:
            dx, dy = dx + variant.shift_m[0], dy + variant.shift_m[1]
        out[obj.name] = (dx, dy, dz, yaw)
    return out


def object_motion(offset: Offset, centre: F64Array) -> F64Array:
    """``X_o`` (4, 4): yaw about the vertical axis through ``centre`` (3,), then translation."""
    c = np.array([centre[0], centre[1], 0.0], dtype=np.float64)
    shift = c + np.asarray(offset[:3], dtype=np.float64)
    return compose(compose(translation(shift), rot_z(offset[3])), translation(-c))


def object_motions(ann: Annotation, offsets: list[dict[str, Offset]]) -> dict[str, F64Array]:
    """Object name → ``X_o`` (B, 4, 4) for the ``B`` variants whose ``object_offsets`` are ``offsets`` in
    the source annotated ``ann``; in ``ann.objects`` order."""
    return {
        o.name: np.stack([object_motion(off[o.name], box_centre(o)) for off in offsets]) for o in ann.objects
    }
