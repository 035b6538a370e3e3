"""Synthetic hand–eye data: a ChArUco board at rest on the table, a device circling it, true extrinsics.

The device's tracker is placed so that its camera (at the example rig's ``T_tracker_cam``) looks at the
board from ``DISTANCE_RANGE_M`` with tilts up to ``TILT_DEG`` about two axes; views are rendered (the
printed board warped by the camera's homography, blurred and noised) or projected (corners plus noise).
"""

from __future__ import annotations

import dataclasses
from datetime import UTC, datetime
from pathlib import Path

import cv2
import numpy as np
import yaml
from PIL import Image
from scipy.spatial.transform import Rotation

from schemas.calibration import CharucoBoard
from schemas.camera import Intrinsics
from schemas.session import SessionManifest
from umigen.calibration.charuco import board_image
from umigen.example import rig
from umigen.geometry import compose, invert, matrix_to_pose7

BOARD = CharucoBoard(squares_x=7, squares_y=5, square_m=0.03, marker_m=0.022, dictionary="DICT_5X5_100")
INTRINSICS = Intrinsics(width=640, height=480, fx=605.2, fy=604.6, cx=318.9, cy=240.7)
DISTANCE_RANGE_M = (0.25, 0.60)
AIM_SPREAD_M = 0.06  # views aim this far (σ) around the board's centre, not all at one point
TILT_DEG = 40.0
PX_PER_M = 8000.0


@dataclasses.dataclass(frozen=True)
class Rig:
    """The truth: ``T_tracker_cam``, ``T_odom_board`` and per view ``T_odom_tracker`` (V, 4, 4)."""

    T_tracker_cam: np.ndarray
    T_odom_board: np.ndarray
    T_odom_tracker: np.ndarray

    def T_cam_board(self) -> np.ndarray:
        return compose(invert(compose(self.T_odom_tracker, self.T_tracker_cam)), self.T_odom_board)


def circling_rig(views: int, rng: np.random.Generator) -> Rig:
    """``views`` camera poses looking at the board's centre from varied directions and distances."""
    T_odom_board = np.eye(4)
    T_odom_board[:3, :3] = Rotation.from_euler("xyz", [100.0, 5.0, -20.0], degrees=True).as_matrix()
    T_odom_board[:3, 3] = [0.1, -0.4, -0.3]
    centre = np.array([BOARD.squares_x * BOARD.square_m / 2, BOARD.squares_y * BOARD.square_m / 2, 0.0])
    T_cams = []
    for _ in range(views):
        tilt = Rotation.from_euler(
            "xyz", [*rng.uniform(-TILT_DEG, TILT_DEG, 2), rng.uniform(-40, 40)], degrees=True
        )
        distance = rng.uniform(*DISTANCE_RANGE_M)
        R_board_cam = tilt.as_matrix()  # camera z along board z (looking into it) before the tilt
        T = np.eye(4)
        T[:3, :3] = R_board_cam
        aim = centre + np.append(rng.normal(0, AIM_SPREAD_M, 2), 0.0)
        T[:3, 3] = aim - distance * R_board_cam[:, 2]
        T_cams.append(T)
    T_odom_cam = compose(T_odom_board, np.stack(T_cams))
    X = rig.T_tracker_cam()
    return Rig(T_tracker_cam=X, T_odom_board=T_odom_board, T_odom_tracker=compose(T_odom_cam, invert(X)))


def project(points_cam: np.ndarray) -> np.ndarray:
    p = points_cam @ INTRINSICS.K().T
    return p[:, :2] / p[:, 2:3]


def noisy_tracker(T_odom_tracker: np.ndarray, sigma_m: float, sigma_deg: float, rng) -> np.ndarray:
    """Tracker poses with Gaussian translation (m) and rotation (degrees, per axis) noise."""
    noise = np.tile(np.eye(4), (len(T_odom_tracker), 1, 1))
    noise[:, :3, :3] = Rotation.from_rotvec(np.radians(rng.normal(0, sigma_deg, (len(noise), 3)))).as_matrix()
    noise[:, :3, 3] = rng.normal(0, sigma_m, (len(noise), 3))
    return compose(T_odom_tracker, noise)


def render_view(T_cam_board: np.ndarray, rng: np.random.Generator, printed: np.ndarray) -> np.ndarray:
    """The camera's RGB image (H, W, 3) uint8 of the printed board at ``T_cam_board``."""
    to_board = np.array([[1 / PX_PER_M, 0, 0.5 / PX_PER_M], [0, 1 / PX_PER_M, 0.5 / PX_PER_M], [0, 0, 1]])
    H = INTRINSICS.K() @ T_cam_board[:3, [0, 1, 3]] @ to_board
    grey = cv2.warpPerspective(
        printed, H, (INTRINSICS.width, INTRINSICS.height), flags=cv2.INTER_AREA, borderValue=140
    ).astype(np.float32)
    grey = cv2.GaussianBlur(grey, (0, 0), 0.7) + rng.normal(0, 2.0, grey.shape)
    grey = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=2)


def printed_board() -> np.ndarray:
    return board_image(BOARD, PX_PER_M)


def write_views_session(root: Path, T_odom_tracker: np.ndarray, images: list[np.ndarray]) -> Path:
    """A session folder (DESIGN.md §4.1) whose colour frames are ``images`` taken at the tracker poses
    ``T_odom_tracker`` (V, 4, 4), 0.5 s apart (the device held still at each; no depth returns)."""
    root.mkdir(parents=True)
    manifest = SessionManifest(
        session_id="board",
        created_at=datetime(2025, 1, 1, tzinfo=UTC),
        task="calibrate",
        intrinsics=INTRINSICS,
        depth_scale=0.00025,
    )
    (root / "session.json").write_text(manifest.model_dump_json())
    (root / "depth").mkdir()
    (root / "color").mkdir()
    times = 0.5 * np.arange(1, len(images) + 1)
    for i, image in enumerate(images):
        Image.fromarray(image).save(root / "color" / f"{i:06d}.png")
        Image.fromarray(np.zeros(image.shape[:2], np.uint16)).save(root / "depth" / f"{i:06d}.png")
    np.savetxt(
        root / "frames.csv",
        np.column_stack([np.arange(len(times)), times]),
        fmt=["%d", "%.6f"],
        delimiter=",",
        header="frame,timestamp_s",
        comments="",
    )
    # Each pose held from 0.2 s before to 0.2 s after its frame, so interpolation returns it exactly.
    t_pose = np.ravel(np.column_stack([times - 0.2, times + 0.2]))
    pose7 = np.repeat(matrix_to_pose7(T_odom_tracker), 2, axis=0)
    np.savetxt(
        root / "poses.csv",
        np.column_stack([t_pose, pose7]),
        fmt="%.9f",
        delimiter=",",
        header="timestamp_s,tx,ty,tz,qx,qy,qz,qw",
        comments="",
    )
    np.savetxt(
        root / "gripper.csv",
        [[0.0, 0.08], [times[-1] + 1, 0.08]],
        fmt="%.6f",
        delimiter=",",
        header="timestamp_s,width_m",
        comments="",
    )
    return root


def write_board_yaml(path: Path, board: CharucoBoard = BOARD) -> Path:
    path.write_text(yaml.safe_dump(board.model_dump()))
    return path
