"""Run simulator jobs in parallel, each in a fresh spawned process.

A process holds at most one rendering environment (``umigen.sim.robosuite_env``), so every job gets its
own process (``max_tasks_per_child=1``) started with ``spawn`` (a forked render context is unusable).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

R = TypeVar("R")


def run_jobs(fn: Callable[..., R], jobs: Sequence[tuple[Any, ...]], workers: int) -> list[R]:
    """``[fn(*job) for job in jobs]``, computed by ``workers`` spawned processes, one job per process.

    ``fn`` must be importable (a module-level function); results come back in ``jobs`` order.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")  # inherited by the children before they import MuJoCo
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, max_tasks_per_child=1) as pool:
        futures = [pool.submit(fn, *job) for job in jobs]
        return [f.result() for f in futures]
