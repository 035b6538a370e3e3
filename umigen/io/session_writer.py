"""Write a session folder (DESIGN.md §4.1) as a recording goes, so that a crash keeps every frame so far.

- ``session.json`` is written first with ``recording.complete: false`` (atomically: a temporary file
  renamed over it) and rewritten with ``complete: true`` by ``close``; a session left incomplete is read
  up to its last complete frame (``umigen.io.session_folder``).
- Each frame's images are written under a temporary name and renamed into place, colour first, and
  only then is its ``frames.csv`` row appended: a row always has its images.
- Every CSV row is written whole and flushed to the operating system at once, so a killed process (not
  a power cut: nothing is fsynced) loses at most the line being written, which readers of a cut-short
  session leave out.

Files: ``frames.csv``, ``depth/<frame>.png`` (uint16 raw units), ``color/<frame>.png`` (uint8 RGB,
aligned to depth) when recorded, ``poses.csv`` (``T_odom_tracker``), ``pose_confidence.csv`` when the
tracker reports one, ``gripper.csv``; frames are numbered 0, 1, 2, … in arrival order.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import TextIO

import numpy as np
from PIL import Image

from schemas.errors import InputError
from schemas.session import RecordingStatus, SessionManifest
from umigen.io.csv_tables import POSE_COLUMNS

PNG_COMPRESS_LEVEL = 1


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class _Table:
    """An append-only CSV whose every row reaches the operating system whole."""

    def __init__(self, path: Path, header: tuple[str, ...]) -> None:
        self.file: TextIO = path.open("w", newline="")
        self.writer = csv.writer(self.file, lineterminator="\n")
        self.row(header)

    def row(self, values: tuple | list) -> None:
        self.writer.writerow(values)
        self.file.flush()

    def close(self) -> None:
        self.file.close()


class SessionWriter:
    """A session folder being recorded at ``root`` (which must not exist, or be empty).

    ``manifest.recording`` must say who records; ``color``: colour frames will be given with every
    depth frame; ``confidence``: poses come with a tracker confidence.
    """

    def __init__(self, root: Path, manifest: SessionManifest, *, color: bool, confidence: bool) -> None:
        if manifest.recording is None:
            raise ValueError("a recorded manifest needs its recording status")
        root = Path(root)
        if root.exists() and (not root.is_dir() or any(root.iterdir())):
            raise InputError(root, "<folder>", "already exists and is not empty")
        (root / "depth").mkdir(parents=True)
        if color:
            (root / "color").mkdir()
        self.root, self.manifest, self.color = root, manifest, color
        self.recording: RecordingStatus = manifest.recording
        self._write_manifest(manifest)
        self.frames = _Table(root / "frames.csv", ("frame", "timestamp_s"))
        self.poses = _Table(root / "poses.csv", POSE_COLUMNS)
        self.gripper = _Table(root / "gripper.csv", ("timestamp_s", "width_m"))
        self.confidence = (
            _Table(root / "pose_confidence.csv", ("timestamp_s", "confidence")) if confidence else None
        )
        self.count = 0

    def _write_manifest(self, manifest: SessionManifest) -> None:
        _write_atomic(
            self.root / "session.json", manifest.model_dump_json(indent=2, exclude_none=True) + "\n"
        )

    def _image(self, folder: str, index: int, image: np.ndarray) -> None:
        final = self.root / folder / f"{index:06d}.png"
        tmp = final.with_name(f".{final.name}.tmp")
        Image.fromarray(image).save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
        os.replace(tmp, final)

    def add_frame(self, timestamp_s: float, depth: np.ndarray, color: np.ndarray | None = None) -> int:
        """Append a depth frame (H, W) uint16 raw units and, when recording colour, its (H, W, 3) uint8
        RGB image aligned to it; returns the frame's number."""
        if self.color != (color is not None):
            raise ValueError("give a colour image with every frame exactly when recording colour")
        index = self.count
        if color is not None:
            self._image("color", index, color)
        self._image("depth", index, depth)
        self.frames.row([index, repr(float(timestamp_s))])
        self.count += 1
        return index

    def add_pose(self, timestamp_s: float, pose: tuple[float, ...], confidence: int | None = None) -> None:
        """Append ``T_odom_tracker`` as ``(tx, ty, tz, qx, qy, qz, qw)`` (metres, unit quaternion)."""
        self.poses.row([repr(float(timestamp_s)), *(str(np.float32(v)) for v in pose)])
        if self.confidence is not None and confidence is not None:
            self.confidence.row([repr(float(timestamp_s)), int(confidence)])

    def add_gripper(self, timestamp_s: float, width_m: float) -> None:
        self.gripper.row([repr(float(timestamp_s)), repr(float(width_m))])

    def close(self, stopped_by: str, notes: list[str]) -> Path:
        """Finish a clean stop: close the tables and mark the manifest complete; returns the folder."""
        for table in (self.frames, self.poses, self.gripper, self.confidence):
            if table is not None:
                table.close()
        status = self.recording.model_copy(update={"complete": True, "stopped_by": stopped_by})
        self._write_manifest(
            self.manifest.model_copy(update={"recording": status, "notes": "; ".join(notes)})
        )
        return self.root


def recording_status(recorder: str, devices: list[str]) -> RecordingStatus:
    """The status ``session.json`` holds while recording."""
    return RecordingStatus(recorder=recorder, complete=False, devices=devices)
