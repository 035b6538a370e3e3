"""The colours every picture uses: one per segment (robot, static scene, each object), grey for what
VAO removed. Tests look for these exact RGB values in rendered pictures."""

from __future__ import annotations

import numpy as np

ROBOT_COLOUR = (255, 140, 0)
STATIC_COLOUR = (70, 130, 180)
OBJECT_COLOURS = ((40, 180, 60), (220, 30, 180), (230, 200, 0), (0, 190, 200), (150, 80, 40))
REMOVED = (160, 160, 160)
BACKGROUND = (255, 255, 255)
INK = (20, 20, 20)
FRUSTUM = (200, 0, 0)
MOTION_STAGE = (215, 215, 215)

ROBOT, STATIC, OBJECT = 0, 1, 2
"""Segment label values, as ``umigen.generation.segments`` numbers them."""


def object_colour(k: int) -> tuple[int, int, int]:
    return OBJECT_COLOURS[k % len(OBJECT_COLOURS)]


def segment_colours(labels: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 colours of segment ``labels`` (...) int: robot, static, then each object."""
    table = np.array([ROBOT_COLOUR, STATIC_COLOUR, *OBJECT_COLOURS], dtype=np.uint8)
    index = np.where(labels >= OBJECT, OBJECT + (labels - OBJECT) % len(OBJECT_COLOURS), labels)
    return table[index]
