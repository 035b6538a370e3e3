"""Frames to an animated GIF (Pillow) or an MP4 (OpenCV, the ``viz`` extra)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from schemas.errors import InputError

VIDEO_SUFFIXES = (".gif", ".mp4")


def write_video(path: Path, frames: Sequence[Image.Image], fps: float) -> Path:
    """Write ``frames`` (equal sizes) at ``fps`` to ``path`` (.gif or .mp4), via a temporary sibling
    renamed at the end."""
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise InputError(path, "--out", f"a video is .gif or .mp4, got {suffix or 'no suffix'}")
    tmp = path.with_name(f".{path.stem}.partial{suffix}")
    try:
        if suffix == ".gif":
            frames[0].save(
                tmp, save_all=True, append_images=list(frames[1:]), duration=round(1000 / fps), loop=0
            )
        else:
            _write_mp4(tmp, frames, fps)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _write_mp4(path: Path, frames: Sequence[Image.Image], fps: float) -> None:
    try:
        import cv2
    except ImportError:
        raise InputError(
            path.with_name(path.name.replace(".partial", "")),
            "--out",
            "MP4 needs OpenCV (pip install 'umigen[viz]'); .gif needs nothing more",
        ) from None
    w, h = frames[0].size
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (w - w % 2, h - h % 2))
    try:
        for frame in frames:
            rgb = np.asarray(frame.convert("RGB"))[: h - h % 2, : w - w % 2]
            writer.write(np.ascontiguousarray(rgb[..., ::-1]))
    finally:
        writer.release()
