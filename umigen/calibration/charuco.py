"""A ChArUco board seen by the depth camera's (aligned) colour stream: corners and the board's pose.

OpenCV's board frame: origin at the board's top-left outer corner, x along the squares of a row, y down
the rows, z into the board; chessboard corners at ``(i · square, j · square, 0)``, i, j ≥ 1. OpenCV ≥ 4.7
(``cv2.aruco.CharucoDetector``) is needed; it ships in ``opencv-python``.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from schemas.calibration import CharucoBoard
from schemas.camera import Intrinsics

MIN_CORNERS = 6
NO_DISTORTION = np.empty(0)  # OpenCV reads empty distortion coefficients as none (what None passes)


@dataclasses.dataclass(frozen=True)
class BoardView:
    """One view of the board: detected corner ``ids`` (C,), their pixels ``corners_px`` (C, 2) and board
    coordinates ``corners_board`` (C, 3) (metres), and ``T_cam_board`` (4, 4) from PnP with its
    reprojection RMS (px)."""

    ids: np.ndarray
    corners_px: np.ndarray
    corners_board: np.ndarray
    T_cam_board: np.ndarray
    reprojection_px: float


def opencv_board(spec: CharucoBoard) -> cv2.aruco.CharucoBoard:
    """The OpenCV board object of ``spec`` (ValueError for an unknown dictionary name)."""
    code = getattr(cv2.aruco, spec.dictionary, None)
    if not isinstance(code, int):
        raise ValueError(f"unknown ArUco dictionary {spec.dictionary!r} (e.g. DICT_5X5_100)")
    board = cv2.aruco.CharucoBoard(
        (spec.squares_x, spec.squares_y),
        spec.square_m,
        spec.marker_m,
        cv2.aruco.getPredefinedDictionary(code),
    )
    board.setLegacyPattern(spec.legacy)
    return board


def board_image(spec: CharucoBoard, px_per_m: float) -> np.ndarray:
    """The board as a printable grey image (H, W) uint8 without margin: pixel ``(u, v)`` covers board
    coordinates ``[u, u + 1) / px_per_m`` × ``[v, v + 1) / px_per_m``."""
    size = tuple(round(n * spec.square_m * px_per_m) for n in (spec.squares_x, spec.squares_y))
    return opencv_board(spec).generateImage(size, marginSize=0, borderBits=1)


def _pose(object_points: np.ndarray, image_points: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, float]:
    ok, rvec, tvec = cv2.solvePnP(object_points, image_points, K, NO_DISTORTION, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise ValueError("PnP failed")
    rvec, tvec = cv2.solvePnPRefineLM(object_points, image_points, K, NO_DISTORTION, rvec, tvec)
    projected, _ = cv2.projectPoints(object_points, rvec, tvec, K, NO_DISTORTION)
    rms = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - image_points) ** 2, axis=1))))
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.reshape(3)
    return T, rms


class BoardDetector:
    """Finds the board's chessboard corners in RGB images of a pinhole camera (no distortion)."""

    def __init__(self, spec: CharucoBoard, intrinsics: Intrinsics, min_corners: int = MIN_CORNERS) -> None:
        self.board = opencv_board(spec)
        self.detector = cv2.aruco.CharucoDetector(self.board)
        self.K = intrinsics.K()
        self.min_corners = min_corners
        self.corners_board = np.asarray(self.board.getChessboardCorners(), dtype=np.float64)

    def view_from_corners(self, ids: np.ndarray, corners_px: np.ndarray) -> BoardView | None:
        """The view of already detected corners (``ids`` (C,), ``corners_px`` (C, 2)), or None when fewer
        than ``min_corners`` or all on one line of the board."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        corners_px = np.asarray(corners_px, dtype=np.float64).reshape(-1, 2)
        board_points = self.corners_board[ids]
        spans_area = np.linalg.matrix_rank(board_points[:, :2] - board_points[0, :2]) == 2
        if len(ids) < self.min_corners or not spans_area:
            return None
        T, rms = _pose(board_points, corners_px, self.K)
        return BoardView(ids, corners_px, board_points, T, rms)

    def detect(self, rgb: np.ndarray) -> BoardView | None:
        """The board's view in ``rgb`` (H, W, 3) uint8, or None when it is not seen well enough."""
        grey = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY) if rgb.ndim == 3 else rgb
        corners, ids, _, _ = self.detector.detectBoard(grey)
        if ids is None:
            return None
        return self.view_from_corners(ids, corners)
