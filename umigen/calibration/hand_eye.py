"""``T_tracker_cam`` by a hand–eye solve: a ChArUco board at rest, seen by the depth camera's colour stream
while the device moves (DESIGN.md §3: ``tracker`` = OpenCV's *gripper*, ``odom`` = its *base*).

For view ``i`` the board's pose in the camera is ``T_cam_board_i = (T_odom_tracker_i @ X)^-1 @ Z`` with
``X = T_tracker_cam`` and ``Z = T_odom_board`` both constant. OpenCV's ``calibrateHandEye`` (Park) gives
``X`` from the per-view PnP poses; ``X`` and ``Z`` are then refined together by least squares on the
corners' reprojection error in pixels, which weighs every corner as its measurement deserves (a PnP
pose's depth is far less certain than its bearing).

Residuals, each with a threshold the solve must meet (``HandEyeThresholds``):

- ``reprojection_rms_px``: corners' RMS distance to their projection through the refined ``X``, ``Z``;
- ``board_spread_mm`` / ``board_spread_deg``: RMS over views of how far the board's pose in ``odom``
  seen by that view alone (``T_odom_tracker_i @ X @ T_cam_board_i``) lies from ``Z``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from umigen.calibration.charuco import BoardDetector, BoardView
from umigen.geometry import compose, interpolate_poses, invert
from umigen.io.session_folder import SessionRecording

MIN_VIEWS = 8
MIN_ROTATION_SPREAD_DEG = 5.0  # the device must turn about at least two axes by this much


@dataclasses.dataclass(frozen=True)
class HandEyeThresholds:
    """The largest residuals a hand–eye result may have (pixels, millimetres, degrees). A good recording
    (corners to 0.3 px, a tracker to 0.5 mm / 0.03°, boards at 0.25–0.6 m) stays near 1.2 px, 1.3 mm
    and 0.3°."""

    reprojection_rms_px: float = 2.0
    board_spread_mm: float = 3.0
    board_spread_deg: float = 0.75

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class HandEyeResult:
    """``T_tracker_cam`` and ``T_odom_board`` (4, 4) with the residuals named in the module docstring."""

    T_tracker_cam: np.ndarray
    T_odom_board: np.ndarray
    views: int
    residuals: dict[str, float]


def _to_matrix(x: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(x[:3]).as_matrix()
    T[:3, 3] = x[3:]
    return T


def _to_vector(T: np.ndarray) -> np.ndarray:
    return np.concatenate([Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]])


def rotation_spread_deg(T_odom_tracker: np.ndarray) -> float:
    """How much the device turned about its second axis: the second singular value (degrees RMS) of the
    rotation vectors of every view relative to their mean orientation."""
    rotations = Rotation.from_matrix(T_odom_tracker[:, :3, :3])
    rel = (rotations.mean().inv() * rotations).as_rotvec()
    return float(np.degrees(np.linalg.svd(rel, compute_uv=False)[1] / np.sqrt(len(rel))))


def _initial(T_odom_tracker: np.ndarray, views: Sequence[BoardView]) -> tuple[np.ndarray, np.ndarray]:
    R_cam_board = [v.T_cam_board[:3, :3] for v in views]
    t_cam_board = [v.T_cam_board[:3, 3] for v in views]
    R, t = cv2.calibrateHandEye(
        list(T_odom_tracker[:, :3, :3]),
        list(T_odom_tracker[:, :3, 3]),
        R_cam_board,
        t_cam_board,
        method=cv2.CALIB_HAND_EYE_PARK,
    )
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, t.reshape(3)
    return X, _mean_pose(_board_in_odom(T_odom_tracker, X, views))


def _board_in_odom(T_odom_tracker: np.ndarray, X: np.ndarray, views: Sequence[BoardView]) -> np.ndarray:
    """(V, 4, 4) ``T_odom_board`` seen by each view alone."""
    return compose(compose(T_odom_tracker, X), np.stack([v.T_cam_board for v in views]))


def _mean_pose(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_matrix(T[:, :3, :3]).mean().as_matrix()
    out[:3, 3] = T[:, :3, 3].mean(axis=0)
    return out


def _reprojection(
    x: np.ndarray, T_tracker_odom: np.ndarray, views: Sequence[BoardView], K: np.ndarray
) -> np.ndarray:
    X, Z = _to_matrix(x[:6]), _to_matrix(x[6:])
    T_cam_board = compose(compose(invert(X), T_tracker_odom), Z)
    out = []
    for T, view in zip(T_cam_board, views, strict=True):
        p = view.corners_board @ T[:3, :3].T + T[:3, 3]
        uv = (p @ K.T)[:, :2] / p[:, 2:3]
        out.append((uv - view.corners_px).reshape(-1))
    return np.concatenate(out)


def solve_hand_eye(T_odom_tracker: np.ndarray, views: Sequence[BoardView], K: np.ndarray) -> HandEyeResult:
    """``T_tracker_cam`` from ``views`` of a board at rest and the tracker's poses ``T_odom_tracker``
    (V, 4, 4) at the same instants; ``K`` (3, 3) is the colour camera's matrix (no distortion).

    Raises ValueError with fewer than ``MIN_VIEWS`` views or too little rotation to solve.
    """
    if len(views) < MIN_VIEWS:
        raise ValueError(f"the board was seen well in {len(views)} views, need at least {MIN_VIEWS}")
    spread = rotation_spread_deg(T_odom_tracker)
    if spread < MIN_ROTATION_SPREAD_DEG:
        raise ValueError(
            f"the device turned too little ({spread:.1f}° about its second axis, need "
            f"{MIN_ROTATION_SPREAD_DEG:g}°): tilt it about two different axes while filming the board"
        )
    X0, Z0 = _initial(T_odom_tracker, views)
    T_tracker_odom = invert(T_odom_tracker)
    fit = least_squares(
        _reprojection, np.concatenate([_to_vector(X0), _to_vector(Z0)]), args=(T_tracker_odom, views, K)
    )
    X, Z = _to_matrix(fit.x[:6]), _to_matrix(fit.x[6:])
    seen = _board_in_odom(T_odom_tracker, X, views)
    offsets = np.linalg.norm(seen[:, :3, 3] - Z[:3, 3], axis=1)
    turns = Rotation.from_matrix(np.swapaxes(seen[:, :3, :3], 1, 2) @ Z[:3, :3]).magnitude()
    residuals = {
        "reprojection_rms_px": float(np.sqrt(np.mean(fit.fun.reshape(-1, 2) ** 2) * 2)),
        "board_spread_mm": float(np.sqrt(np.mean(offsets**2)) * 1000.0),
        "board_spread_deg": float(np.degrees(np.sqrt(np.mean(turns**2)))),
    }
    return HandEyeResult(T_tracker_cam=X, T_odom_board=Z, views=len(views), residuals=residuals)


def session_views(
    rec: SessionRecording, detector: BoardDetector, stride: int = 1
) -> tuple[np.ndarray, list[BoardView]]:
    """The board views in every ``stride``-th colour frame of ``rec`` and ``T_odom_tracker`` (V, 4, 4) at
    their timestamps (frames outside the pose stream's span are skipped)."""
    t_pose = rec.pose_timestamps_s
    times, views = [], []
    for i in range(0, rec.num_frames, stride):
        t = rec.frame_timestamps_s[i]
        if not (t_pose[0] <= t <= t_pose[-1]):
            continue
        view = detector.detect(rec.color(i))
        if view is not None:
            times.append(t)
            views.append(view)
    poses = interpolate_poses(np.asarray(times), t_pose, rec.T_odom_tracker) if times else np.zeros((0, 4, 4))
    return poses, views
