"""What one picture of one frame shows, as plain arrays: points, what VAO removed, boxes, the camera.

Everything is in the base frame (metres); colours are (3,) or (M, 3) uint8 RGB.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.camera import Intrinsics
from umigen.geometry import apply
from umigen.viz.palette import MOTION_STAGE, object_colour

Colour = tuple[int, int, int]
FRUSTUM_DEPTH_M = 0.08


@dataclasses.dataclass(frozen=True)
class Box3:
    """A box drawn as its 12 edges: axis-aligned ``[lo, hi]`` moved by ``T_base_box`` (4, 4)."""

    lo: np.ndarray
    hi: np.ndarray
    colour: Colour
    T_base_box: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))

    def edges(self) -> np.ndarray:
        """(12, 2, 3) segment end points in the base frame."""
        corners = np.array(
            [[self.hi[i] if (c >> i) & 1 else self.lo[i] for i in range(3)] for c in range(8)], dtype=float
        )
        corners = apply(self.T_base_box, corners)
        pairs = [(a, a | (1 << i)) for a in range(8) for i in range(3) if not (a >> i) & 1]
        return np.stack([corners[[a, b]] for a, b in pairs])


def frustum_edges(
    T_base_cam: np.ndarray, intrinsics: Intrinsics, depth_m: float = FRUSTUM_DEPTH_M
) -> np.ndarray:
    """(8, 2, 3) segments of a camera's view pyramid to ``depth_m`` (base frame)."""
    w, h = intrinsics.width, intrinsics.height
    pixels = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float)
    rays = np.stack(
        [
            (pixels[:, 0] - intrinsics.cx) / intrinsics.fx,
            (pixels[:, 1] - intrinsics.cy) / intrinsics.fy,
            np.ones(4),
        ],
        axis=1,
    )
    far = apply(T_base_cam, rays * depth_m)
    origin = T_base_cam[:3, 3]
    sides = [np.stack([origin, c]) for c in far]
    rim = [np.stack([far[i], far[(i + 1) % 4]]) for i in range(4)]
    return np.stack(sides + rim)


@dataclasses.dataclass(frozen=True)
class FrameLayers:
    """One frame's picture: ``points`` (M, 3) with ``colours`` (M, 3) uint8, ``removed`` (K, 3) points
    drawn grey beneath them, ``boxes``, the camera frustum segments (S, 2, 3) and a title."""

    points: np.ndarray
    colours: np.ndarray
    removed: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    boxes: tuple[Box3, ...] = ()
    frustum: np.ndarray | None = None
    title: str = ""

    def extent_points(self) -> np.ndarray:
        """The points a view should fit: kept, removed, and the boxes' corners."""
        corners = [b.edges().reshape(-1, 3) for b in self.boxes]
        return np.concatenate([self.points, self.removed.reshape(-1, 3), *corners])


@dataclasses.dataclass(frozen=True)
class StageBar:
    start: int
    end: int
    colour: Colour
    label: str


@dataclasses.dataclass(frozen=True)
class Timeline:
    """An episode's stages (coloured bars), its gripper opening (T,) and the current frame."""

    length: int
    stages: tuple[StageBar, ...] = ()
    gripper: np.ndarray | None = None

    @classmethod
    def of(cls, length: int, stages=(), object_names: list[str] | None = None, gripper=None) -> Timeline:
        """From annotation stages (``kind``, ``start``, ``end``, ``object``): motion grey, skills in their
        object's colour."""
        names = object_names or []
        bars = []
        for s in stages:
            if s.kind == "skill" and s.object in names:
                colour, label = object_colour(names.index(s.object)), f"skill {s.object}"
            else:
                colour, label = MOTION_STAGE, s.kind
            bars.append(StageBar(s.start, s.end, colour, label))
        return cls(length, tuple(bars), None if gripper is None else np.asarray(gripper, dtype=float))
