"""The example's tabletop: triangle meshes with known poses in the base frame.

Base frame (DESIGN.md §3): z up, the table top is the plane ``z = 0``, the robot base sits at the origin
on the table's back edge and the workspace lies at ``x > 0``. Every mesh is stored in its own local
frame; its pose ``T_base_mesh`` places it (``p_base = T_base_mesh @ p_mesh``).

- ``table``: a 1.2 × 1.2 × 0.03 m slab whose top face is ``z = 0``.
- ``kiwi``: the manipulated object, an ellipsoid of semi-axes (29, 23.5, 22.5) mm (long axis local x);
  local origin at its centre.
- ``plate``: the target, a cylinder of radius 65 mm and height 15 mm; local origin at its bottom centre.
- ``finger_left`` / ``finger_right``: the gripper's two fingers (``umigen.example.rig``), posed per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from umigen.geometry import apply, compose, rot_z, translation

CPU = o3d.core.Device("CPU:0")  # where the ray-casting scene holds its meshes

KIWI_SEMI_AXES_M = (0.029, 0.0235, 0.0225)
PLATE_RADIUS_M = 0.065
PLATE_HEIGHT_M = 0.015
TABLE_SIZE_M = (1.2, 1.2, 0.03)
TABLE_CENTER_XY_M = (0.4, 0.0)

# Where the example's placements are drawn from (base frame, metres / radians).
KIWI_X_RANGE_M = (0.42, 0.56)
KIWI_Y_RANGE_M = (-0.17, -0.06)
KIWI_YAW_RANGE_RAD = (-0.45, 0.45)
PLATE_X_RANGE_M = (0.42, 0.54)
PLATE_Y_RANGE_M = (0.10, 0.17)


@dataclass(frozen=True)
class Mesh:
    """A named triangle mesh in its local frame.

    ``vertices`` (V, 3) float64 metres, ``triangles`` (F, 3) int32 indices, ``color`` (3,) RGB in [0, 1].
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    color: tuple[float, float, float]


@dataclass(frozen=True)
class Layout:
    """Where one demo's objects start: ``T_base_kiwi`` and ``T_base_plate`` (4, 4), and the kiwi's yaw
    about base z when placed (``place_yaw_rad``)."""

    T_base_kiwi: np.ndarray
    T_base_plate: np.ndarray
    place_yaw_rad: float


def _from_legacy(name: str, mesh: o3d.geometry.TriangleMesh, color: tuple[float, float, float]) -> Mesh:
    return Mesh(
        name=name,
        vertices=np.asarray(mesh.vertices, dtype=np.float64).copy(),
        triangles=np.asarray(mesh.triangles, dtype=np.int32).copy(),
        color=color,
    )


def box_mesh(name: str, size_m: tuple[float, float, float], color: tuple[float, float, float]) -> Mesh:
    """An axis-aligned box of extents ``size_m`` centred on its local origin."""
    box = o3d.geometry.TriangleMesh.create_box(*size_m)
    box.translate(-0.5 * np.asarray(size_m, dtype=np.float64))
    return _from_legacy(name, box, color)


def kiwi_mesh() -> Mesh:
    """The kiwi: a unit sphere scaled to ``KIWI_SEMI_AXES_M``, centred on its local origin."""
    sphere = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=24)
    mesh = _from_legacy("kiwi", sphere, (0.50, 0.36, 0.20))
    return Mesh(mesh.name, mesh.vertices * np.asarray(KIWI_SEMI_AXES_M), mesh.triangles, mesh.color)


def plate_mesh() -> Mesh:
    """The plate: a closed cylinder standing on its local origin (z from 0 to ``PLATE_HEIGHT_M``)."""
    cyl = o3d.geometry.TriangleMesh.create_cylinder(
        radius=PLATE_RADIUS_M, height=PLATE_HEIGHT_M, resolution=64, split=1
    )
    cyl.translate((0.0, 0.0, 0.5 * PLATE_HEIGHT_M))
    return _from_legacy("plate", cyl, (0.92, 0.91, 0.86))


def table_mesh() -> Mesh:
    """The table slab, centred so that its top face is the local (and base) plane z = 0."""
    slab = box_mesh("table", TABLE_SIZE_M, (0.58, 0.61, 0.66))
    return Mesh(slab.name, slab.vertices - [0.0, 0.0, 0.5 * TABLE_SIZE_M[2]], slab.triangles, slab.color)


def T_base_table() -> np.ndarray:
    """The table's pose in base (4, 4): a translation to ``TABLE_CENTER_XY_M``."""
    return translation(np.array([*TABLE_CENTER_XY_M, 0.0]))


def kiwi_resting_pose(x: float, y: float, yaw: float, support_z: float) -> np.ndarray:
    """``T_base_kiwi`` (4, 4) of the kiwi lying on a horizontal surface at height ``support_z``."""
    centre = np.array([x, y, support_z + KIWI_SEMI_AXES_M[2]])
    return compose(translation(centre), rot_z(yaw))


def sample_layouts(n: int, rng: np.random.Generator) -> list[Layout]:
    """Draw ``n`` layouts spread over the placement ranges by Latin hypercube sampling: for each of the
    kiwi's x, y and yaw and the plate's x and y, every demo falls in its own ``1/n`` slice of the range
    (slices shuffled per quantity), so even three demos cover the workspace. The kiwi's yaw once placed
    on the plate is its initial yaw plus a uniform ±0.3 rad turn."""
    ranges = np.array([KIWI_X_RANGE_M, KIWI_Y_RANGE_M, KIWI_YAW_RANGE_RAD, PLATE_X_RANGE_M, PLATE_Y_RANGE_M])
    strata = np.stack([rng.permutation(n) for _ in ranges], axis=1)
    unit = (strata + rng.random(strata.shape)) / n
    values = ranges[:, 0] + unit * (ranges[:, 1] - ranges[:, 0])
    turns = rng.uniform(-0.3, 0.3, size=n)
    return [
        Layout(
            T_base_kiwi=kiwi_resting_pose(kx, ky, kyaw, support_z=0.0),
            T_base_plate=translation(np.array([px, py, 0.0])),
            place_yaw_rad=float(kyaw + turn),
        )
        for (kx, ky, kyaw, px, py), turn in zip(values, turns, strict=True)
    ]


def raycasting_scene(meshes: list[Mesh], T_base_mesh: np.ndarray) -> o3d.t.geometry.RaycastingScene:
    """An Open3D ray-casting scene of ``meshes`` posed by ``T_base_mesh`` (M, 4, 4), in the base frame.

    Geometry id ``i`` of a hit is ``meshes[i]``.
    """
    scene = o3d.t.geometry.RaycastingScene()
    for mesh, pose in zip(meshes, T_base_mesh, strict=True):
        verts = apply(pose, mesh.vertices).astype(np.float32)
        triangles = mesh.triangles.astype(np.uint32)
        scene.add_triangles(
            o3d.core.Tensor(verts, o3d.core.float32, CPU), o3d.core.Tensor(triangles, o3d.core.uint32, CPU)
        )
    return scene
