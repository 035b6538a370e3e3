"""What the bag reader and the recorder share about librealsense streams: the streams used, colour
formats turned into RGB, pinhole intrinsics at librealsense's float32 precision, depth–colour alignment."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyrealsense2 as rs

from schemas.camera import Intrinsics
from schemas.errors import InputError

# Colour formats that can be turned into RGB, and how.
TO_RGB: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "rgb8": lambda a: a,
    "bgr8": lambda a: a[..., ::-1],
    "rgba8": lambda a: a[..., :3],
    "bgra8": lambda a: a[..., 2::-1],
}


@dataclasses.dataclass(frozen=True)
class Streams:
    """The streams used: (sensor, profile) pairs; colour and pose may be absent."""

    depth: tuple[rs.sensor, rs.video_stream_profile]
    color: tuple[rs.sensor, rs.video_stream_profile] | None
    pose: tuple[rs.sensor, rs.stream_profile] | None

    def all(self) -> list[tuple[rs.sensor, rs.stream_profile]]:
        return [s for s in (self.depth, self.color, self.pose) if s is not None]


def f32(value: float) -> float:
    """The shortest decimal that rounds to the same float32 as ``value`` (librealsense's precision)."""
    return float(str(np.float32(value)))


def pinhole_intrinsics(source: Path | str, profile: rs.video_stream_profile) -> Intrinsics:
    """The stream's pinhole intrinsics (pixels); a stream with lens distortion is refused, since the
    session format has no place for it (the error names ``source``)."""
    k = profile.get_intrinsics()
    if any(c != 0.0 for c in k.coeffs):
        raise InputError(
            source,
            f"{profile.stream_name()} intrinsics",
            f"distortion {k.model.name} {list(k.coeffs)} not supported",
        )
    return Intrinsics(
        width=k.width, height=k.height, fx=f32(k.fx), fy=f32(k.fy), cx=f32(k.ppx), cy=f32(k.ppy)
    )


def aligned(depth: rs.video_stream_profile, color: rs.video_stream_profile) -> bool:
    """Whether the colour stream is aligned to the depth stream: same size and intrinsics, no distortion."""
    kd, kc = depth.get_intrinsics(), color.get_intrinsics()
    fields = ("width", "height", "fx", "fy", "ppx", "ppy")
    return all(getattr(kc, f) == getattr(kd, f) for f in fields) and not any(kc.coeffs)
