"""``umigen ingest recording.bag --gripper FILE [--trim]``: a RealSense bag made a session folder
beside it (``<bag stem>.session/``), with the gripper log the bag cannot carry, and optionally only the
depth frames the poses (and gripper log) cover (docs/session.md).

The folder is made once: a re-run with the same bag, gripper log and trim reuses it (``bag.json``
inside records what it was made from); other inputs are refused rather than silently mixed.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from pathlib import Path

from schemas.errors import InputError
from umigen.io.csv_tables import read_numeric_csv, read_pose_csv

MADE_FROM = "bag.json"
GRIPPER_COLUMNS = ("timestamp_s", "width_m")


def is_bag(path: Path) -> bool:
    return path.suffix.lower() == ".bag"


def session_folder_of(bag: Path) -> Path:
    return bag.with_name(f"{bag.stem}.session")


def _made_from(bag: Path, gripper: Path, trim: bool) -> dict:
    stat = bag.stat()
    return {
        "bag": str(bag.resolve()),
        "bag_size": stat.st_size,
        "bag_mtime_ns": stat.st_mtime_ns,
        "gripper_sha256": hashlib.sha256(gripper.read_bytes()).hexdigest(),
        "trim": trim,
    }


def covered_span(session: Path) -> tuple[float, float]:
    """[start, end] seconds that both the poses and the gripper log cover."""
    poses = read_pose_csv(session / "poses.csv")[:, 0]
    grip = read_numeric_csv(session / "gripper.csv", GRIPPER_COLUMNS)[:, 0]
    return max(poses[0], grip[0]), min(poses[-1], grip[-1])


def trim_frames(session: Path, bag: Path) -> int:
    """Keep only the rows of ``frames.csv`` inside ``covered_span``; returns how many were dropped."""
    frames_csv = session / "frames.csv"
    lines = frames_csv.read_text().splitlines()
    stamps = read_numeric_csv(frames_csv, ("frame", "timestamp_s"))[:, 1]
    start, end = covered_span(session)
    keep = (stamps >= start) & (stamps <= end)
    if not keep.any():
        raise InputError(
            bag,
            "--trim",
            f"no depth frame lies in the span the poses and gripper cover ({start:.3f}..{end:.3f} s)",
        )
    body = [line for line in lines[1:] if line.strip()]
    frames_csv.write_text(
        "\n".join([lines[0], *[row for row, k in zip(body, keep, strict=True) if k]]) + "\n"
    )
    return int((~keep).sum())


def _refuse_uncovered(session: Path, bag: Path) -> None:
    stamps = read_numeric_csv(session / "frames.csv", ("frame", "timestamp_s"))[:, 1]
    start, end = covered_span(session)
    outside = int(((stamps < start) | (stamps > end)).sum())
    if outside:
        raise InputError(
            bag,
            "poses",
            f"{outside} of {len(stamps)} depth frames lie outside the span the poses and gripper cover "
            f"({start:.3f}..{end:.3f} s): pass --trim to keep the covered ones",
        )


def bag_session(bag: Path, gripper: Path | None, trim: bool) -> Path:
    """The session folder of ``bag`` (made now, or reused when made from the same inputs)."""
    from umigen.io.realsense_bag import bag_to_session

    if gripper is None:
        raise InputError(
            bag, "--gripper", "a bag carries no gripper signal: give --gripper gripper.csv (docs/session.md)"
        )
    if not gripper.is_file():
        raise InputError(gripper, "--gripper", "file not found")
    read_numeric_csv(gripper, GRIPPER_COLUMNS)
    if not bag.is_file():
        raise InputError(bag, "<file>", "recording not found")
    out = session_folder_of(bag)
    made = _made_from(bag, gripper, trim)
    if out.exists():
        marker = out / MADE_FROM
        if marker.is_file() and json.loads(marker.read_text()) == made:
            return out
        raise InputError(
            out, "<folder>", "exists, made from other inputs (or not by umigen ingest): remove it"
        )
    staging = out.with_name(f".{out.name}.partial-{uuid.uuid4().hex[:8]}")
    try:
        bag_to_session(bag, staging, task=bag.stem)
        shutil.copyfile(gripper, staging / "gripper.csv")
        if trim:
            trim_frames(staging, bag)
        else:
            _refuse_uncovered(staging, bag)
        (staging / MADE_FROM).write_text(json.dumps(made, indent=2) + "\n")
        os.rename(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out


def sessions_of(inputs: list[Path], gripper: Path | None, trim: bool) -> list[Path]:
    """Session folders for ``inputs``: folders as given, bags made session folders; ``--gripper`` and
    ``--trim`` apply to bags only."""
    bags = [p for p in inputs if is_bag(p)]
    if len(bags) > 1 and gripper is not None:
        raise InputError(
            "<command line>", "--gripper", "one gripper log fits one bag: ingest bags one at a time"
        )
    if not bags and (gripper is not None or trim):
        raise InputError(
            "<command line>", "--gripper/--trim", "only for a .bag (a session folder has its own gripper.csv)"
        )
    return [bag_session(p, gripper, trim) if is_bag(p) else p for p in inputs]
