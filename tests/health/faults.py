"""Faults planted in a copy of an example session, each as a recording would show it."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np

from umigen.example import GroundTruth
from umigen.geometry import matrix_to_pose7, pose7_to_matrix

POSE_HEADER = "timestamp_s,tx,ty,tz,qx,qy,qz,qw"


def copy_session(session: Path, dest: Path) -> Path:
    shutil.copytree(session, dest)
    return dest


def _read(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _write(path: Path, header: str, table: np.ndarray, fmt: list[str]) -> None:
    np.savetxt(path, table, fmt=fmt, delimiter=",", header=header, comments="")


def _edit_poses(session: Path, edit) -> None:
    table = _read(session / "poses.csv")
    T = edit(table[:, 0], pose7_to_matrix(table[:, 1:]))
    _write(
        session / "poses.csv",
        POSE_HEADER,
        np.column_stack([table[:, 0], matrix_to_pose7(T)]),
        ["%.6f"] + ["%.9f"] * 7,
    )


def tracking_jump(session: Path, at_s: float, jump_m: float = 0.02) -> None:
    """From ``at_s`` on, every pose is ``jump_m`` off along odom x (a relocalisation)."""

    def edit(t: np.ndarray, T: np.ndarray) -> np.ndarray:
        T[t >= at_s, 0, 3] += jump_m
        return T

    _edit_poses(session, edit)


def drift(session: Path, total_m: float = 0.01) -> None:
    """The poses drift linearly by ``total_m`` over the recording, along the table's normal (base up)."""
    up_odom = GroundTruth.load(session).T_base_odom[2, :3]  # base z in odom: row 2 of R_base_odom

    def edit(t: np.ndarray, T: np.ndarray) -> np.ndarray:
        T[:, :3, 3] += np.outer((t - t[0]) / (t[-1] - t[0]) * total_m, up_odom)
        return T

    _edit_poses(session, edit)


def stream_offset(session: Path, offset_s: float = 0.040) -> None:
    """Depth frames stamped ``offset_s`` late relative to the pose stream."""
    frames = _read(session / "frames.csv")
    frames[:, 1] += offset_s
    _write(session / "frames.csv", "frame,timestamp_s", frames, ["%d", "%.6f"])


def drop_frames(session: Path, frames: list[int]) -> None:
    """Depth (and colour) frames ``frames`` lost: their rows and images gone."""
    table = _read(session / "frames.csv")
    keep = ~np.isin(table[:, 0].astype(int), frames)
    for i in frames:
        (session / "depth" / f"{i:06d}.png").unlink()
        (session / "color" / f"{i:06d}.png").unlink()
    _write(session / "frames.csv", "frame,timestamp_s", table[keep], ["%d", "%.6f"])


def confidence(session: Path, low_from_s: float, low_to_s: float) -> None:
    """A pose_confidence.csv: high (3) except low (1) in ``[low_from_s, low_to_s)``."""
    t = _read(session / "poses.csv")[:, 0]
    level = np.where((t >= low_from_s) & (t < low_to_s), 1, 3)
    with (session / "pose_confidence.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["timestamp_s", "confidence"])
        writer.writerows([f"{a:.6f}", int(b)] for a, b in zip(t, level, strict=True))
