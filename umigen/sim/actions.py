"""The benchmark's 10-D action and state vectors, and their translation to robosuite's action.

- action ``(10,)``: target ``T_base_ee`` as xyz + rot6d (first two rows of ``R_base_ee``) + gripper
  command (robosuite convention: -1 open, +1 close).
- agent_pos ``(10,)``: measured ``T_base_ee`` as xyz + rot6d + gripper opening (metres between fingers).

robosuite's action for an absolute, world-frame ``OSC_POSE`` arm is ``(7,)``: xyz, rotation vector, gripper.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from umigen.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix

ACTION_DIM = 10
OPEN, CLOSE = -1.0, 1.0


def pose_vector(T_base_ee: np.ndarray, last: float) -> np.ndarray:
    """``(10,)`` float32: xyz and rot6d of ``T_base_ee`` (4, 4), then ``last`` (gripper value)."""
    return np.concatenate([T_base_ee[:3, 3], matrix_to_rot6d(T_base_ee[:3, :3]), [last]]).astype(np.float32)


def vector_pose(vec: np.ndarray) -> np.ndarray:
    """``T_base_ee`` (4, 4) float64 from the first 9 entries (xyz + rot6d) of a 10-D vector."""
    vec = np.asarray(vec, dtype=np.float64)
    T = np.eye(4)
    T[:3, :3] = rot6d_to_matrix(vec[3:9])
    T[:3, 3] = vec[:3]
    return T


def to_robosuite(action: np.ndarray) -> np.ndarray:
    """robosuite's ``(7,)`` action (xyz, rotvec, gripper) from a benchmark ``(10,)`` action."""
    action = np.asarray(action, dtype=np.float64)
    if action.shape != (ACTION_DIM,) or not np.all(np.isfinite(action)):
        raise ValueError(f"action must be a finite ({ACTION_DIM},) vector, got shape {action.shape}")
    T = vector_pose(action)
    rotvec = Rotation.from_matrix(T[:3, :3]).as_rotvec()
    return np.concatenate([T[:3, 3], rotvec, [np.clip(action[9], OPEN, CLOSE)]])
