"""``umigen calibrate``'s solves recover synthetic truth at realistic noise and refuse corrupted input.

Realistic noise: detected board corners σ = 0.3 px per axis; the tracker's poses σ = 0.5 mm per axis
and 0.03° per axis (a T265 at rest); touched points σ = 0.5 mm. The hand–eye views follow the advice of
docs/calibrate.md: 60 views, tilts up to 40° about two axes, distances 0.25–0.6 m, aims spread over
the board; 20 touched points over 0.4 × 0.6 m and 0.25 m of height, each held still for 1 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from schemas.calibration import CharucoBoard, MountOffsets
from schemas.errors import InputError
from tests.calibration.board_views import (
    BOARD,
    INTRINSICS,
    circling_rig,
    noisy_tracker,
    printed_board,
    project,
    render_view,
    write_board_yaml,
    write_views_session,
)
from umigen.calibration import solves
from umigen.calibration.charuco import BoardDetector
from umigen.calibration.hand_eye import HandEyeThresholds, solve_hand_eye
from umigen.calibration.rigid_fit import fit_rigid
from umigen.example import rig
from umigen.example.trajectory import T_base_odom
from umigen.geometry import apply, compose, invert, matrix_to_pose7
from umigen.io.session_folder import read_calibration, write_calibration

CORNER_PX, TRACKER_M, TRACKER_DEG, TOUCH_M = 0.3, 0.0005, 0.03, 0.0005
VIEWS = 60


def pose_error(T_true: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """(translation mm, rotation degrees) between two poses."""
    d = invert(T_true) @ T
    return float(np.linalg.norm(d[:3, 3]) * 1000), float(
        np.degrees(Rotation.from_matrix(d[:3, :3]).magnitude())
    )


def projected_views(seed: int):
    rng = np.random.default_rng(seed)
    truth = circling_rig(VIEWS, rng)
    detector = BoardDetector(BOARD, INTRINSICS)
    views = []
    for T in truth.T_cam_board():
        corners = project(detector.corners_board @ T[:3, :3].T + T[:3, 3])
        views.append(
            detector.view_from_corners(
                np.arange(len(corners)), corners + rng.normal(0, CORNER_PX, corners.shape)
            )
        )
    return truth, views, noisy_tracker(truth.T_odom_tracker, TRACKER_M, TRACKER_DEG, rng)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_hand_eye_recovers_T_tracker_cam_within_1mm_and_0_2deg(seed):
    truth, views, T_odom_tracker = projected_views(seed)
    result = solve_hand_eye(T_odom_tracker, views, INTRINSICS.K())
    mm, deg = pose_error(truth.T_tracker_cam, result.T_tracker_cam)
    assert mm < 1.0 and deg < 0.2
    limits = HandEyeThresholds().as_dict()
    assert all(result.residuals[k] <= limits[k] for k in limits)


@pytest.fixture(scope="module")
def board_session(tmp_path_factory):
    """A session filming the rendered board (detection, session reading and solve end to end)."""
    rng = np.random.default_rng(7)
    truth = circling_rig(VIEWS, rng)
    printed = printed_board()
    images = [render_view(T, rng, printed) for T in truth.T_cam_board()]
    root = tmp_path_factory.mktemp("handeye")
    poses = noisy_tracker(truth.T_odom_tracker, TRACKER_M, TRACKER_DEG, rng)
    return truth, write_views_session(root / "board", poses, images), write_board_yaml(root / "board.yaml")


def test_hand_eye_from_a_recorded_session_of_the_board(board_session):
    truth, session, board = board_session
    result = solves.hand_eye(session, board)
    mm, deg = pose_error(truth.T_tracker_cam, result.T_tracker_cam)
    assert mm < 1.0 and deg < 0.2
    assert pose_error(truth.T_odom_board, result.T_odom_board)[0] < 2.0
    assert result.solve.samples == VIEWS and set(result.solve.inputs) == {"board", "board.yaml"}
    assert result.solve.residuals["reprojection_rms_px"] <= result.solve.thresholds["reprojection_rms_px"]


def test_hand_eye_refuses_a_board_measured_wrong(board_session, tmp_path):
    """A board printed at 97 % scale but described at its nominal size: every PnP distance is 3 % off,
    the views disagree, and the residual check refuses the result."""
    _, session, _ = board_session
    wrong = write_board_yaml(
        tmp_path / "board.yaml", BOARD.model_copy(update={"square_m": 0.0291, "marker_m": 0.0213})
    )
    with pytest.raises(InputError, match=r"T_tracker_cam: refused: \w+ .* exceeds its threshold"):
        solves.hand_eye(session, wrong)


def test_hand_eye_refuses_poses_out_of_step_with_the_images():
    """Half the views paired with another view's tracker pose (a pose stream from the wrong clock)."""
    _, views, T_odom_tracker = projected_views(0)
    shuffled = T_odom_tracker.copy()
    shuffled[::2] = T_odom_tracker[::2][::-1]
    result = solve_hand_eye(shuffled, views, INTRINSICS.K())
    with pytest.raises(InputError, match="refused"):
        solves.refuse_above(result.residuals, HandEyeThresholds().as_dict(), Path("s"), "T_tracker_cam")


def test_hand_eye_needs_rotation_about_two_axes():
    _, views, T_odom_tracker = projected_views(0)
    still = np.repeat(T_odom_tracker[:1], len(views), axis=0)
    with pytest.raises(ValueError, match="turned too little"):
        solve_hand_eye(still, views, INTRINSICS.K())


# --- base: touched points ------------------------------------------------------------------------------

TOUCHED_BASE_M = np.array(
    [[0.30, -0.30, 0.0], [0.70, -0.30, 0.0], [0.70, 0.30, 0.0], [0.30, 0.30, 0.0],
     [0.50, 0.0, 0.20], [0.55, -0.15, 0.05], [0.40, 0.15, 0.15], [0.65, 0.15, 0.02],
     [0.35, -0.05, 0.25], [0.60, -0.25, 0.12], [0.45, 0.25, 0.08], [0.50, 0.05, 0.0],
     [0.30, 0.0, 0.12], [0.70, 0.0, 0.12], [0.50, -0.30, 0.18], [0.50, 0.30, 0.18],
     [0.40, -0.20, 0.22], [0.62, 0.22, 0.24], [0.42, 0.10, 0.0], [0.66, -0.10, 0.06]]
)  # fmt: skip
WORKSPACE_CORNERS_BASE_M = np.array([[x, y, z] for x in (0.3, 0.7) for y in (-0.3, 0.3) for z in (0.0, 0.25)])
DWELL_S, TRACKER_HZ = 1.0, 200.0


def write_touch_session(tmp_path: Path, seed: int, corrupt: int | None = None) -> tuple[Path, Path]:
    """touches.csv and poses.csv of the TCP touching ``TOUCHED_BASE_M`` with the example's device.

    ``corrupt``: the index of a touch written 2 cm off (a point touched at the wrong mark)."""
    rng = np.random.default_rng(seed)
    times = 2.0 + 3.0 * np.arange(len(TOUCHED_BASE_M))
    yaw = rng.uniform(-0.5, 0.5, len(times))
    T_base_ee = np.stack([np.eye(4)] * len(times))
    T_base_ee[:, :3, :3] = Rotation.from_euler(
        "zx", np.column_stack([yaw, np.full_like(yaw, np.pi)])
    ).as_matrix()
    T_base_ee[:, :3, 3] = TOUCHED_BASE_M + rng.normal(0, TOUCH_M, TOUCHED_BASE_M.shape)
    T_odom_tracker = compose(compose(invert(T_base_odom()), T_base_ee), invert(rig.T_tracker_ee()))
    held = np.arange(-DWELL_S / 2, DWELL_S / 2, 1 / TRACKER_HZ)  # the tip held still, the tracker at 200 Hz
    t_pose = np.ravel(times[:, None] + held[None])
    T_odom_tracker = noisy_tracker(np.repeat(T_odom_tracker, len(held), axis=0), TRACKER_M, TRACKER_DEG, rng)
    pose7 = matrix_to_pose7(T_odom_tracker)
    poses = tmp_path / "poses.csv"
    np.savetxt(poses, np.column_stack([t_pose, pose7]), fmt="%.9f", delimiter=",",
               header="timestamp_s,tx,ty,tz,qx,qy,qz,qw", comments="")  # fmt: skip
    written = TOUCHED_BASE_M.copy()
    if corrupt is not None:
        written[corrupt, 0] += 0.02
    touches = tmp_path / "touches.csv"
    np.savetxt(touches, np.column_stack([times, written]), fmt="%.6f", delimiter=",",
               header="timestamp_s,x_m,y_m,z_m", comments="")  # fmt: skip
    return touches, poses


def workspace_error_mm(T_base_odom_true: np.ndarray, T: np.ndarray) -> float:
    """The largest distance (mm) between a workspace corner mapped through the fitted ``T_base_odom`` and
    the true one: the error where clouds are placed (a translation at ``odom``'s origin, wherever the
    tracker started, mixes in the rotation error times that lever)."""
    p_odom = apply(invert(T_base_odom_true), WORKSPACE_CORNERS_BASE_M)
    return float(np.linalg.norm(apply(T, p_odom) - WORKSPACE_CORNERS_BASE_M, axis=1).max() * 1000)


def test_touched_points_recover_T_base_odom_within_1mm_and_0_2deg_in_40_noise_draws(tmp_path):
    for seed in range(40):
        touches, poses = write_touch_session(tmp_path, seed)
        T, solve = solves.touched_points(touches, poses, rig.T_tracker_ee())
        _, deg = pose_error(T_base_odom(), T)
        assert workspace_error_mm(T_base_odom(), T) < 1.0 and deg < 0.2, seed
        assert solve.residuals["rms_mm"] < solve.thresholds["rms_mm"]
    assert solve.samples == len(TOUCHED_BASE_M) and set(solve.inputs) == {"touches.csv", "poses.csv"}


def test_holding_the_tip_still_averages_the_tracker_jitter(tmp_path):
    errors_mm = {dwell_s: [] for dwell_s in (0.0, DWELL_S)}
    for seed in range(10):
        touches, poses = write_touch_session(tmp_path, seed)
        for dwell_s, errors in errors_mm.items():
            T, _ = solves.touched_points(touches, poses, rig.T_tracker_ee(), dwell_s=dwell_s)
            errors.append(workspace_error_mm(T_base_odom(), T))
    assert np.median(errors_mm[DWELL_S]) < 0.8 * np.median(errors_mm[0.0])


def test_a_point_touched_at_the_wrong_mark_is_refused(tmp_path):
    touches, poses = write_touch_session(tmp_path, 0, corrupt=2)
    with pytest.raises(InputError, match=r"touches.csv: T_base_odom: refused: rms_mm"):
        solves.touched_points(touches, poses, rig.T_tracker_ee())


def test_points_on_a_line_are_refused():
    line = np.column_stack([np.linspace(0, 0.3, 5), np.zeros(5), np.zeros(5)])
    with pytest.raises(ValueError, match="nearly on a line"):
        fit_rigid(line, line)


def test_rigid_fit_is_exact_without_noise():
    rng = np.random.default_rng(0)
    p_b = rng.uniform(-0.3, 0.3, (6, 3))
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.3, -1.2, 2.0]).as_matrix()
    T[:3, 3] = [0.4, -0.1, 0.2]
    fit = fit_rigid(apply(T, p_b), p_b)
    np.testing.assert_allclose(fit.T_a_b, T, atol=1e-12)
    assert fit.rms_mm < 1e-9


# --- base: board at a known pose, mount offsets, the file ----------------------------------------------


def test_board_at_a_known_base_pose_gives_T_base_odom(board_session, tmp_path):
    truth, session, board = board_session
    T_base_odom_true = T_base_odom()
    T_base_board = compose(T_base_odom_true, truth.T_odom_board)
    pose_file = tmp_path / "board_pose.yaml"
    pose_file.write_text(yaml.safe_dump({"T_base_board": T_base_board.tolist()}))
    T, solve = solves.board_at_base_pose(pose_file, solves.hand_eye(session, board))
    mm, deg = pose_error(T_base_odom_true, T)
    assert mm < 2.0 and deg < 0.2
    assert "board_pose.yaml" in solve.inputs and solve.residuals["reprojection_rms_px"] > 0


def test_mount_offsets_as_matrix_or_translation_and_angles(tmp_path):
    by_angles = MountOffsets(translation_m=(0.0, -0.035, -0.18), rpy_deg=(180.0, 0.0, 0.0))
    np.testing.assert_allclose(by_angles.as_array(), rig.T_tracker_ee(), atol=1e-12)
    path = tmp_path / "mount.yaml"
    path.write_text(yaml.safe_dump({"T_tracker_ee": rig.T_tracker_ee().tolist()}))
    T, solve = solves.mount_offsets(path)
    np.testing.assert_array_equal(T, rig.T_tracker_ee())
    assert solve.method == "mount CAD offsets" and list(solve.inputs) == ["mount.yaml"]
    path.write_text(yaml.safe_dump({"T_tracker_ee": np.eye(4).tolist(), "translation_m": [0, 0, 0]}))
    with pytest.raises(InputError, match=r"mount\.yaml: T_tracker_ee: give either"):
        solves.mount_offsets(path)


def test_calibration_yaml_keeps_residuals_and_input_hashes(tmp_path):
    touches, poses = write_touch_session(tmp_path, 0)
    mount = tmp_path / "mount.yaml"
    mount.write_text(yaml.safe_dump({"T_tracker_ee": rig.T_tracker_ee().tolist()}))
    ee = solves.mount_offsets(mount)
    cal = solves.calibration(
        (rig.T_tracker_cam(), ee[1]), solves.touched_points(touches, poses, ee[0]), ee, (0.25, 1.0)
    )
    back = read_calibration(write_calibration(tmp_path / "calibration.yaml", cal))
    assert back == cal
    assert back.solves["T_base_odom"].inputs["touches.csv"] == solves.file_sha256(touches)
    assert set(back.solves["T_base_odom"].residuals) == {"rms_mm", "max_mm"}


def test_an_unknown_board_dictionary_is_one_line(tmp_path, board_session):
    _, session, _ = board_session
    bad = write_board_yaml(
        tmp_path / "board.yaml",
        CharucoBoard.model_construct(**{**BOARD.model_dump(), "dictionary": "DICT_NOPE"}),
    )
    with pytest.raises(InputError, match="T_tracker_cam: unknown ArUco dictionary 'DICT_NOPE'"):
        solves.hand_eye(session, bad)
