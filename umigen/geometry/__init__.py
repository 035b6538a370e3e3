"""Rigid transforms (``T_a_b``, ``p_a = T_a_b @ p_b``), pinhole cameras and point sampling."""

from umigen.geometry.camera import deproject_depth, project_points, visible_mask
from umigen.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix
from umigen.geometry.sampling import (
    farthest_point_indices,
    farthest_point_order,
    persistent_voxel_indices,
    point_neighbours,
    voxel_downsample_indices,
)
from umigen.geometry.transforms import (
    apply,
    compose,
    interpolate_poses,
    invert,
    matrix_to_pose7,
    pose7_to_matrix,
    rot_z,
    rotate,
    translation,
)

__all__ = [
    "apply",
    "compose",
    "deproject_depth",
    "farthest_point_indices",
    "farthest_point_order",
    "interpolate_poses",
    "invert",
    "matrix_to_pose7",
    "matrix_to_rot6d",
    "persistent_voxel_indices",
    "point_neighbours",
    "pose7_to_matrix",
    "project_points",
    "rot6d_to_matrix",
    "rot_z",
    "rotate",
    "translation",
    "visible_mask",
    "voxel_downsample_indices",
]
