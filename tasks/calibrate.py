"""``umigen calibrate``: the solves of ``umigen.calibration.solves`` chosen by which inputs are given,
assembled into one calibration.yaml (a transform not solved again comes from ``start_from``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from schemas.calibration import Calibration, Solve
from schemas.errors import InputError
from umigen.calibration import solves
from umigen.calibration.hand_eye import HandEyeThresholds
from umigen.io.session_folder import read_calibration, write_calibration


@dataclasses.dataclass(frozen=True)
class CalibrationInputs:
    """What ``umigen calibrate`` was given (None: not given)."""

    mount: Path | None = None
    hand_eye_session: Path | None = None
    board: Path | None = None
    stride: int = 1
    touches: Path | None = None
    touch_poses: Path | None = None
    board_pose: Path | None = None
    start_from: Path | None = None
    depth_range_m: tuple[float, float] | None = None
    max_reprojection_px: float = HandEyeThresholds.reprojection_rms_px
    max_board_spread_mm: float = HandEyeThresholds.board_spread_mm
    max_board_spread_deg: float = HandEyeThresholds.board_spread_deg
    max_touch_rms_mm: float = solves.PointFitThresholds.rms_mm
    max_touch_max_mm: float = solves.PointFitThresholds.max_mm

    def hand_eye_limits(self) -> HandEyeThresholds:
        return HandEyeThresholds(
            self.max_reprojection_px, self.max_board_spread_mm, self.max_board_spread_deg
        )

    def touch_limits(self) -> solves.PointFitThresholds:
        return solves.PointFitThresholds(self.max_touch_rms_mm, self.max_touch_max_mm)


def _previous(inputs: CalibrationInputs, name: str, flag: str):
    if inputs.start_from is None:
        raise InputError(
            "<command line>", flag, f"needed for {name} (or --from an existing calibration.yaml)"
        )
    old = read_calibration(inputs.start_from)
    solve = (old.solves or {}).get(name) or Solve(method=f"kept from {inputs.start_from.name}")
    return getattr(old, name).as_array(), solve


def _both(a: Path | None, b: Path | None, flags: str, solve: str) -> tuple[Path, Path] | None:
    """The pair of inputs one solve needs (None: neither given); one given alone is refused."""
    if a is None and b is None:
        return None
    if a is None or b is None:
        raise InputError("<command line>", flags, f"{solve} needs both")
    return a, b


def calibrate(out: Path, inputs: CalibrationInputs) -> Calibration:
    """Solve what ``inputs`` allow, keep the rest from ``inputs.start_from``, write ``out``; nothing is
    written when a solve is refused."""
    session_board = _both(inputs.hand_eye_session, inputs.board, "--session/--board", "the hand-eye solve")
    touches = _both(inputs.touches, inputs.touch_poses, "--touches/--touch-poses", "the point fit")
    if touches is not None and inputs.board_pose is not None:
        raise InputError("<command line>", "--board-pose", "give --touches or --board-pose, not both")
    ee = solves.mount_offsets(inputs.mount) if inputs.mount else _previous(inputs, "T_tracker_ee", "--mount")
    hand_eye = None
    if session_board is not None:
        hand_eye = solves.hand_eye(*session_board, inputs.hand_eye_limits(), inputs.stride)
        cam = (hand_eye.T_tracker_cam, hand_eye.solve)
    else:
        cam = _previous(inputs, "T_tracker_cam", "--session")
    if touches is not None:
        base = solves.touched_points(*touches, ee[0], inputs.touch_limits())
    elif inputs.board_pose is not None:
        if hand_eye is None:
            raise InputError(
                "<command line>", "--board-pose", "needs the hand-eye session (--session, --board)"
            )
        base = solves.board_at_base_pose(inputs.board_pose, hand_eye)
    else:
        base = _previous(inputs, "T_base_odom", "--touches")
    depth_range = inputs.depth_range_m
    if depth_range is None:
        depth_range = read_calibration(inputs.start_from).depth_range_m if inputs.start_from else (0.1, 2.0)
    cal = solves.calibration(cam, base, ee, depth_range)
    write_calibration(out, cal)
    return cal
