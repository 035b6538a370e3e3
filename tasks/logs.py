"""What each task run did, in one line a person reads on the dashboard (its run logs), e.g.
``demo_1: 115 frames, depth holes 3 % (median), 4096 points, 2.4 s``. Outside a Prefect run (a task's
function called directly) the line is dropped."""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress

import numpy as np

from schemas.episode import Episode


def say(line: str) -> None:
    from prefect.exceptions import MissingContextError
    from prefect.logging import get_run_logger

    with suppress(MissingContextError):
        get_run_logger().info(line)


@contextmanager
def timed() -> Iterator[dict[str, float]]:
    """``{"s": seconds}`` once the block ends."""
    clock = {"start": time.perf_counter(), "s": 0.0}
    try:
        yield clock
    finally:
        clock["s"] = time.perf_counter() - clock["start"]


def fill(episodes: Sequence[Episode], points: int) -> tuple[float, int]:
    """Mean fraction of ``points`` the clouds hold (VAO can leave fewer visible) and the fewest held."""
    counts = np.concatenate([e.point_count for e in episodes]) if episodes else np.zeros(1)
    return float(counts.mean() / points), int(counts.min())


def generated_line(name: str, episodes: Sequence[Episode], points: int, vao: bool, seconds: float) -> str:
    frames = sum(e.length for e in episodes)
    line = f"{name}: {len(episodes)} episodes, {frames:,} frames"
    if vao and episodes:
        mean, least = fill(episodes, points)
        line += f", VAO left {100 * mean:.0f} % of {points} points per frame (fewest {least})"
    return f"{line}, {seconds:.1f} s"
