"""The solves of ``umigen calibrate``, from files to transforms with their residuals and input hashes.

Each solve returns its transform and a ``schemas.calibration.Solve`` (method, samples, residuals,
thresholds, the SHA-256 of every input), and refuses a result whose residual is above its threshold:
an ``InputError`` naming the input and the residual. ``calibration(...)`` assembles calibration.yaml.

- ``T_tracker_ee``: ``mount_offsets(mount.yaml)``: the device's CAD offsets (no residual: given).
- ``T_tracker_cam``: ``hand_eye(session, board.yaml)``: a session filming a ChArUco board at rest
  (``umigen.calibration.hand_eye``).
- ``T_base_odom``: ``touched_points(touches.csv, poses.csv, T_tracker_ee)``: the TCP touching known base
  positions (a rigid point-set fit), or ``board_at_base_pose(board_pose.yaml, hand-eye result)``: the
  board of the hand–eye session lying at a known base pose (``T_base_odom = T_base_board @ T_odom_board⁻¹``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from schemas.calibration import BoardPose, Calibration, CharucoBoard, MountOffsets, Solve
from schemas.errors import InputError
from schemas.transform import Transform
from umigen.calibration.charuco import BoardDetector
from umigen.calibration.hand_eye import HandEyeThresholds, session_views, solve_hand_eye
from umigen.calibration.rigid_fit import fit_rigid
from umigen.geometry import apply, compose, interpolate_poses, invert
from umigen.io.csv_tables import read_numeric_csv
from umigen.io.file_hash import file_sha256, folder_sha256
from umigen.io.session_folder import read_poses, read_session
from umigen.io.yaml_model import read_yaml_model

TOUCH_COLUMNS = ("timestamp_s", "x_m", "y_m", "z_m")


@dataclasses.dataclass(frozen=True)
class PointFitThresholds:
    """The largest distances (mm) of touched points from their fitted positions."""

    rms_mm: float = 2.0
    max_mm: float = 4.0

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class HandEye:
    """The hand–eye solve's result: ``T_tracker_cam``, ``T_odom_board`` (4, 4) and its Solve."""

    T_tracker_cam: np.ndarray
    T_odom_board: np.ndarray
    solve: Solve


def refuse_above(residuals: dict[str, float], thresholds: dict[str, float], file: Path, field: str) -> None:
    """InputError naming ``file`` and ``field`` for the first residual above its threshold."""
    for name, limit in thresholds.items():
        if residuals[name] > limit:
            listed = ", ".join(f"{k} {v:.3g}" for k, v in residuals.items())
            message = f"refused: {name} {residuals[name]:.3g} exceeds its threshold {limit:g} ({listed})"
            raise InputError(file, field, message)


def mount_offsets(path: Path) -> tuple[np.ndarray, Solve]:
    """``T_tracker_ee`` from the mount's CAD offsets file."""
    offsets = read_yaml_model(Path(path), MountOffsets, "mount offsets")
    return offsets.as_array(), Solve(method="mount CAD offsets", inputs={Path(path).name: file_sha256(path)})


def hand_eye(
    session: Path, board_path: Path, thresholds: HandEyeThresholds | None = None, stride: int = 1
) -> HandEye:
    """``T_tracker_cam`` from a session's colour frames of the board at ``board_path`` (board.yaml)."""
    thresholds = thresholds or HandEyeThresholds()
    board = read_yaml_model(Path(board_path), CharucoBoard, "board")
    rec = read_session(Path(session))
    if not rec.has_color():
        raise InputError(rec.root / rec.files.color_dir, "<folder>", "hand-eye needs the colour frames")
    try:
        detector = BoardDetector(board, rec.manifest.intrinsics)
        T_odom_tracker, views = session_views(rec, detector, stride)
        result = solve_hand_eye(T_odom_tracker, views, rec.manifest.intrinsics.K())
    except ValueError as err:
        raise InputError(session, "T_tracker_cam", str(err)) from None
    refuse_above(result.residuals, thresholds.as_dict(), Path(session), "T_tracker_cam")
    solve = Solve(
        method="ChArUco hand-eye (OpenCV Park, refined on reprojection)",
        samples=result.views,
        residuals=result.residuals,
        thresholds=thresholds.as_dict(),
        inputs={Path(session).name: folder_sha256(session), Path(board_path).name: file_sha256(board_path)},
    )
    return HandEye(result.T_tracker_cam, result.T_odom_board, solve)


def touched_points(
    touches: Path,
    poses: Path,
    T_tracker_ee: np.ndarray,
    thresholds: PointFitThresholds | None = None,
    tip_ee_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    dwell_s: float = 0.5,
) -> tuple[np.ndarray, Solve]:
    """``T_base_odom`` from ``touches.csv`` (``timestamp_s,x_m,y_m,z_m``: when the tip touched which base
    position) and the session's ``poses.csv`` on the same clock; the tip sits at ``tip_ee_m`` in ee and
    is held still for ``dwell_s`` around each touch (``tip_at_touches``)."""
    thresholds = thresholds or PointFitThresholds()
    table = read_numeric_csv(Path(touches), TOUCH_COLUMNS)
    t_pose, T_odom_tracker = read_poses(Path(poses))
    T_odom_ee = compose(T_odom_tracker, T_tracker_ee)
    try:
        p_ee_tip = np.asarray(tip_ee_m, dtype=np.float64)
        p_odom = tip_at_touches(table[:, 0], t_pose, T_odom_ee, p_ee_tip, dwell_s)
    except ValueError as err:
        raise InputError(touches, "timestamp_s", f"touches outside the poses' span ({err})") from None
    try:
        fit = fit_rigid(table[:, 1:4], p_odom)
    except ValueError as err:
        raise InputError(touches, "x_m..z_m", str(err)) from None
    residuals = {"rms_mm": fit.rms_mm, "max_mm": fit.max_mm}
    refuse_above(residuals, thresholds.as_dict(), Path(touches), "T_base_odom")
    solve = Solve(
        method="touched points, rigid fit (Kabsch)",
        samples=len(table),
        residuals=residuals,
        thresholds=thresholds.as_dict(),
        inputs={Path(touches).name: file_sha256(touches), Path(poses).name: file_sha256(poses)},
    )
    return fit.T_a_b, solve


def tip_at_touches(
    t_touch_s: np.ndarray, t_pose_s: np.ndarray, T_odom_ee: np.ndarray, p_ee_tip: np.ndarray, dwell_s: float
) -> np.ndarray:
    """The tip's position in ``odom`` (N, 3) at each touch time ``t_touch_s`` (N,): the mean of
    ``p_odom = T_odom_ee(t) @ p_ee_tip`` over the pose stream ``T_odom_ee`` (K, 4, 4) stamped ``t_pose_s``
    (K,) within ``dwell_s`` centred on the touch (and at the touch itself, interpolated), so the tracker's
    jitter while the tip is held still averages out. ``dwell_s = 0`` reads the pose at the touch only."""
    half_s = dwell_s / 2
    held_s = [np.concatenate([[t], t_pose_s[np.abs(t_pose_s - t) <= half_s]]) for t in t_touch_s]
    p_odom = apply(interpolate_poses(np.concatenate(held_s), t_pose_s, T_odom_ee), p_ee_tip[None])[:, 0]
    counts = np.array([len(h) for h in held_s])
    return np.add.reduceat(p_odom, np.cumsum(counts) - counts, axis=0) / counts[:, None]


def board_at_base_pose(board_pose: Path, result: HandEye) -> tuple[np.ndarray, Solve]:
    """``T_base_odom`` from the hand–eye session's board lying at a known ``T_base_board`` (a YAML file
    ``T_base_board: 4×4``); its residuals are the hand–eye solve's."""
    data = read_yaml_model(Path(board_pose), BoardPose, "board pose")
    T = compose(data.T_base_board.as_array(), invert(result.T_odom_board))
    solve = result.solve.model_copy(
        update={
            "method": "board at a known base pose, through the hand-eye solve",
            "inputs": {**result.solve.inputs, Path(board_pose).name: file_sha256(board_pose)},
        }
    )
    return T, solve


def calibration(
    T_tracker_cam: tuple[np.ndarray, Solve],
    T_base_odom: tuple[np.ndarray, Solve],
    T_tracker_ee: tuple[np.ndarray, Solve],
    depth_range_m: tuple[float, float],
) -> Calibration:
    """calibration.yaml's content: the three transforms, the depth range, and how each was obtained."""
    parts = {"T_tracker_cam": T_tracker_cam, "T_base_odom": T_base_odom, "T_tracker_ee": T_tracker_ee}
    return Calibration(
        **{name: Transform.from_array(T) for name, (T, _) in parts.items()},
        depth_range_m=depth_range_m,
        solves={name: solve for name, (_, solve) in parts.items()},
    )
