"""The simulated Cloud-UMI device: its frames, fixed extrinsics, fingers and depth camera.

Frames (DESIGN.md §3, ``T_a_b`` maps frame ``b`` to frame ``a``: ``p_a = T_a_b @ p_b``):

- ``tracker``: the T265 body frame as librealsense reports it: x right, y up, z backward (opposite to
  the direction the device points).
- ``ee``: the tool centre point between the fingertips, axes like an OpenCV camera looking along the
  approach: x right (the fingers open along ±x), y down (towards the handle), z forward (approach).
- ``cam``: the L515 depth optical frame (OpenCV: x right, y down, z forward).

Placement, written in device axes (x right, y down, z forward) with the tracker at the origin:

- TCP 180 mm in front of the tracker and 35 mm below it.
- L515 100 mm behind and 50 mm above the tracker, 10 mm to the right, pitched 8° down towards the
  fingers, with sub-degree mounting errors (0.6° about device y, -0.4° about device z). Mounted that far
  back (as the paper describes), the grasp point is 293 mm from the camera: beyond the L515's 250 mm
  minimum range, so the object in the fingers keeps returning depth while the fingers' rear parts
  (nearer than 250 mm) do not: about a quarter of the finger pixels return depth.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from schemas.camera import Intrinsics
from umigen.example.scene import Mesh, box_mesh
from umigen.geometry import compose, invert, translation

# Device axes -> T265 body axes: x stays, y (down) -> -y (up), z (forward) -> -z (backward).
_R_TRACKER_DEVICE = np.diag([1.0, -1.0, -1.0])

TCP_IN_DEVICE_M = (0.0, 0.035, 0.18)
CAM_IN_DEVICE_M = (0.010, -0.050, -0.100)
CAM_PITCH_DOWN_DEG = 8.0
CAM_MOUNT_ERROR_DEG = (0.6, -0.4)  # (about device y, about device z), after the pitch

OPEN_WIDTH_M = 0.085
FINGER_SIZE_M = (0.012, 0.022, 0.072)  # (thickness along ee x, depth along ee y, length along ee z)
FINGER_TIP_BEYOND_TCP_M = 0.012
FINGER_COLOR = (0.15, 0.35, 0.75)

# The L515's 640x480 depth stream as calibrated on a unit (pixel centres at integer coordinates).
L515_INTRINSICS_640 = Intrinsics(width=640, height=480, fx=605.2, fy=604.6, cx=318.9, cy=240.7)
DEPTH_SCALE_M = 0.00025
L515_MIN_RANGE_M = 0.25
L515_MAX_RANGE_M = 9.0
DEPTH_RANGE_M = (0.25, 1.0)


def _rigid(R: np.ndarray, t: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def T_tracker_ee() -> np.ndarray:
    """The TCP in the tracker body frame (4, 4)."""
    return _rigid(_R_TRACKER_DEVICE, tuple(_R_TRACKER_DEVICE @ np.asarray(TCP_IN_DEVICE_M)))


def T_tracker_cam() -> np.ndarray:
    """The L515 optical frame in the tracker body frame (4, 4)."""
    yaw, roll = CAM_MOUNT_ERROR_DEG
    # Pitching the optical axis (device z) down towards device +y is a rotation about x by -pitch.
    R_device_cam = Rotation.from_euler("xyz", [-CAM_PITCH_DOWN_DEG, yaw, roll], degrees=True).as_matrix()
    T_device_cam = _rigid(R_device_cam, CAM_IN_DEVICE_M)
    return compose(_rigid(_R_TRACKER_DEVICE, (0.0, 0.0, 0.0)), T_device_cam)


def T_ee_cam() -> np.ndarray:
    """The L515 optical frame in the ee frame (4, 4): ``T_ee_cam = T_tracker_ee^-1 @ T_tracker_cam``."""
    return compose(invert(T_tracker_ee()), T_tracker_cam())


def l515_intrinsics(width: int, height: int) -> Intrinsics:
    """The depth intrinsics at ``width`` × ``height``, scaled from the calibrated 640 × 480 stream."""
    base = L515_INTRINSICS_640
    sx, sy = width / base.width, height / base.height
    return Intrinsics(
        width=width,
        height=height,
        fx=base.fx * sx,
        fy=base.fy * sy,
        cx=(base.cx + 0.5) * sx - 0.5,
        cy=(base.cy + 0.5) * sy - 0.5,
    )


def finger_meshes() -> list[Mesh]:
    """The left and right finger boxes, each centred on its local origin (posed by ``T_ee_fingers``)."""
    return [box_mesh(f"finger_{side}", FINGER_SIZE_M, FINGER_COLOR) for side in ("left", "right")]


def T_ee_fingers(width_m: float) -> np.ndarray:
    """Poses (2, 4, 4) of the left and right fingers in the ee frame at opening ``width_m``.

    The fingers' inner (pad) faces lie on the planes ``x = ∓width_m / 2``; their tips reach
    ``FINGER_TIP_BEYOND_TCP_M`` beyond the TCP along the approach axis (ee z).
    """
    thickness, _, length = FINGER_SIZE_M
    z_centre = FINGER_TIP_BEYOND_TCP_M - 0.5 * length
    x_centre = 0.5 * width_m + 0.5 * thickness
    return np.stack([translation(np.array([sx * x_centre, 0.0, z_centre])) for sx in (-1.0, 1.0)])
