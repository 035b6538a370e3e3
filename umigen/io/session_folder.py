"""The handheld session folder of DESIGN.md §4.1: strict parsing into typed values, lazy image reads.

```
<session>/session.json  frames.csv  depth/000000.png  [color/000000.png]  poses.csv  gripper.csv
          [calibration.yaml]  [pose_confidence.csv]
```

``pose_confidence.csv`` (``timestamp_s,confidence``, optional) is the tracker's confidence (a T265's
0 failed, 1 low, 2 medium, 3 high) as ``umigen record`` writes it.

A session whose manifest says ``recording.complete: false`` was cut short (its recorder died): it is
read up to its last complete frame: a CSV's last line without its line end is left out, and so are
the frames after the last one with its image written and inside the pose and gripper streams' span.
``SessionRecording.cut_short`` says what was left out.

``session.json`` may name other relative locations for these in an optional ``files`` object
(``{"frames": ..., "poses": ..., "gripper": ..., "depth_dir": ..., "color_dir": ...}``). Every file the
session is read from (``session.json`` and each image included) must lie inside the session folder once
links are followed: a symbolic link to anywhere else is refused, naming the file.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError
from pydantic import BaseModel, ConfigDict, ValidationError
from scipy.spatial.transform import Rotation

from schemas.bounds import MAX_GRIPPER_WIDTH_M
from schemas.calibration import Calibration
from schemas.errors import InputError
from schemas.session import SessionManifest
from umigen.io.atomic import write_atomic
from umigen.io.csv_tables import read_numeric_csv, read_pose_csv
from umigen.io.yaml_model import read_yaml_model


class SessionFiles(BaseModel):
    """Relative locations of a session's parts (defaults: DESIGN.md §4.1)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    frames: str = "frames.csv"
    poses: str = "poses.csv"
    gripper: str = "gripper.csv"
    depth_dir: str = "depth"
    color_dir: str = "color"
    calibration: str = "calibration.yaml"
    confidence: str = "pose_confidence.csv"


@dataclasses.dataclass(frozen=True)
class SessionRecording:
    """A parsed session: timestamps and streams in memory, images read on demand.

    ``frame_timestamps_s`` (T,), ``pose_timestamps_s`` (K,), ``T_odom_tracker`` (K, 4, 4),
    ``gripper_timestamps_s`` (G,), ``gripper_width_m`` (G,); ``confidence`` (C, 2) timestamps and tracker
    confidence, or None without ``pose_confidence.csv``; ``cut_short``: None for a complete recording,
    else what of it was read.
    """

    root: Path
    manifest: SessionManifest
    files: SessionFiles
    frame_ids: np.ndarray
    frame_timestamps_s: np.ndarray
    pose_timestamps_s: np.ndarray
    T_odom_tracker: np.ndarray
    gripper_timestamps_s: np.ndarray
    gripper_width_m: np.ndarray
    calibration: Calibration | None
    confidence: np.ndarray | None = None
    cut_short: str | None = None

    @property
    def num_frames(self) -> int:
        return len(self.frame_ids)

    def depth_path(self, i: int) -> Path:
        """Frame ``i``'s depth image (InputError if a link takes it outside the session folder)."""
        return contained(self.root, self.root / self.files.depth_dir / f"{int(self.frame_ids[i]):06d}.png")

    def color_path(self, i: int) -> Path:
        return contained(self.root, self.root / self.files.color_dir / f"{int(self.frame_ids[i]):06d}.png")

    def has_color(self) -> bool:
        return contained(self.root, self.root / self.files.color_dir).is_dir()

    def depth_m(self, i: int) -> np.ndarray:
        """Depth of frame ``i`` in metres, (H, W) float32; 0 where there is no return."""
        raw = read_png(self.depth_path(i), "depth", np.uint16, self.manifest)
        return raw.astype(np.float32) * np.float32(self.manifest.depth_scale)

    def color(self, i: int) -> np.ndarray:
        """Colour of frame ``i``, (H, W, 3) uint8 RGB."""
        return read_png(self.color_path(i), "color", np.uint8, self.manifest)


def read_png(path: Path, field: str, dtype: type, manifest: SessionManifest) -> np.ndarray:
    """A PNG as an array of ``dtype`` whose size must match the manifest's intrinsics."""
    if not path.is_file():
        raise InputError(path, field, "image missing")
    want = (manifest.intrinsics.height, manifest.intrinsics.width)
    try:
        with Image.open(path) as img:
            if img.size != want[::-1]:  # before decoding a byte: a small file may declare a huge image
                w, h = img.size
                raise InputError(path, field, f"is {w}x{h}, the intrinsics say {want[1]}x{want[0]}")
            img.load()
            array = np.array(img)
    except (OSError, UnidentifiedImageError, SyntaxError, Image.DecompressionBombError) as err:
        raise InputError(path, field, f"unreadable image ({err})") from None
    if dtype == np.uint16 and array.dtype in (np.int32, np.uint16) and array.ndim == 2:
        array = array.astype(np.uint16)
    elif dtype == np.uint8 and array.ndim == 3 and array.shape[2] == 4:
        array = array[..., :3]
    colour = dtype == np.uint8
    kind = " RGB" if colour else ""
    if (
        array.dtype != dtype
        or array.shape[:2] != want
        or (colour and (array.ndim != 3 or array.shape[2] != 3))
    ):
        raise InputError(
            path,
            field,
            f"expected {dtype.__name__} {want[1]}x{want[0]}{kind}, got {array.dtype} {array.shape}",
        )
    return array


def contained(root: Path, path: Path) -> Path:
    """``path``, or InputError naming it when following its links lands outside ``root``."""
    real = path.resolve()
    if not real.is_relative_to(root.resolve()):
        raise InputError(path, "<file>", f"a link to {real}, outside the session folder {root}")
    return path


def _inside(root: Path, rel: str, field: str) -> Path:
    """``root / rel`` for a location ``session.json`` names: neither ``..`` nor a link may leave ``root``."""
    if not Path(os.path.normpath(root / rel)).is_relative_to(os.path.normpath(root)):
        raise InputError(root / "session.json", f"files.{field}", f"path {rel!r} escapes the session folder")
    return contained(root, root / rel)


def read_manifest(root: Path) -> tuple[SessionManifest, SessionFiles]:
    path = contained(root, root / "session.json")
    if not path.is_file():
        raise InputError(path, "<file>", "missing")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise InputError(path, "<json>", f"invalid JSON ({err.msg} at line {err.lineno})") from None
    if not isinstance(data, dict):
        raise InputError(path, "<root>", "must be a JSON object")
    files_data = data.pop("files", {})
    try:
        manifest = SessionManifest.model_validate(data)
        files = SessionFiles.model_validate(files_data)
    except ValidationError as err:
        raise InputError.from_validation(path, err) from None
    for name, rel in files.model_dump().items():
        _inside(root, rel, name)
    return manifest, files


def read_calibration(path: Path) -> Calibration:
    """Parse a ``calibration.yaml`` (DESIGN.md §4.1) into a validated Calibration."""
    return read_yaml_model(path, Calibration, "calibration")


def write_calibration(path: Path, calibration: Calibration) -> Path:
    """Write ``calibration`` as ``calibration.yaml`` at ``path``, atomically (a sibling temporary file
    renamed over it); returns ``path``."""
    path = Path(path)
    text = yaml.safe_dump(calibration.to_yaml_dict(), sort_keys=False, default_flow_style=None)
    return write_atomic(path, text)


def read_poses(path: Path, cut_short: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A ``poses.csv``: timestamps (K,) s and ``T_odom_tracker`` (K, 4, 4)."""
    table = read_pose_csv(path, cut_short)
    quat = table[:, 4:8]
    norms = np.linalg.norm(quat, axis=1)
    T = np.zeros((len(table), 4, 4))
    T[:, :3, :3] = Rotation.from_quat(quat / norms[:, None]).as_matrix()
    T[:, :3, 3] = table[:, 1:4]
    T[:, 3, 3] = 1.0
    return table[:, 0], T


def read_session(root: Path, calibration: Path | None = None) -> SessionRecording:
    """Parse a session folder; images are checked for presence now and decoded on demand.

    ``calibration`` overrides the session's own ``calibration.yaml``; with neither, the recording's
    ``calibration`` is None (the caller must supply one before applying it).
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(root, "<folder>", "session folder not found")
    manifest, files = read_manifest(root)
    partial = manifest.recording is not None and not manifest.recording.complete
    frames_path = _inside(root, files.frames, "frames")
    frames = read_numeric_csv(frames_path, ("frame", "timestamp_s"), cut_short=partial)
    ids = frames[:, 0]
    if np.any(ids != np.round(ids)) or np.any(ids < 0) or len(np.unique(ids)) != len(ids):
        raise InputError(frames_path, "frame", "frame numbers must be unique non-negative integers")
    stamps = frames[:, 1]
    pose_t, T_odom_tracker = read_poses(_inside(root, files.poses, "poses"), partial)
    grip = read_numeric_csv(
        _inside(root, files.gripper, "gripper"),
        ("timestamp_s", "width_m"),
        {"width_m": (0.0, MAX_GRIPPER_WIDTH_M)},
        partial,
    )
    confidence_path = _inside(root, files.confidence, "confidence")
    confidence = (
        read_numeric_csv(confidence_path, ("timestamp_s", "confidence"), cut_short=partial)
        if confidence_path.is_file()
        else None
    )
    cal_path = Path(calibration) if calibration else _inside(root, files.calibration, "calibration")
    cal = read_calibration(cal_path) if (calibration or cal_path.is_file()) else None
    rec = SessionRecording(
        root=root,
        manifest=manifest,
        files=files,
        frame_ids=ids.astype(np.int64),
        frame_timestamps_s=stamps,
        pose_timestamps_s=pose_t,
        T_odom_tracker=T_odom_tracker,
        gripper_timestamps_s=grip[:, 0],
        gripper_width_m=grip[:, 1],
        calibration=cal,
        confidence=confidence,
    )
    if partial:
        rec = _last_complete_frame(rec)
    for i in range(rec.num_frames):
        if not rec.depth_path(i).is_file():
            raise InputError(rec.depth_path(i), "depth", f"image missing for frame {int(rec.frame_ids[i])}")
    return rec


def _last_complete_frame(rec: SessionRecording) -> SessionRecording:
    """``rec`` (cut short) up to its last complete frame: the frames before the first one whose images are
    missing or that the pose and gripper streams do not cover; ``cut_short`` says how many it keeps."""
    t = rec.frame_timestamps_s
    covered = (t <= min(rec.pose_timestamps_s[-1], rec.gripper_timestamps_s[-1])) & (
        t >= max(rec.pose_timestamps_s[0], rec.gripper_timestamps_s[0])
    )
    written = np.array(
        [
            rec.depth_path(i).is_file() and (not rec.has_color() or rec.color_path(i).is_file())
            for i in range(len(t))
        ]
    )
    missing = np.flatnonzero(~(covered & written))
    n = int(missing[0]) if missing.size else len(t)
    if n == 0:
        raise InputError(rec.root / "session.json", "recording", "cut short before its first complete frame")
    note = f"recording cut short (not stopped cleanly): read {n} of {len(t)} frames, to t = {t[n - 1]:.3f} s"
    keep = slice(0, n)
    return dataclasses.replace(rec, frame_ids=rec.frame_ids[keep], frame_timestamps_s=t[keep], cut_short=note)
