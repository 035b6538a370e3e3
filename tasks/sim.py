"""Collect scripted-expert episodes in simulation (``umigen.sim``, imported when first run)."""

from __future__ import annotations

from prefect import task

from schemas.episode import Episode
from tasks.caching import cached
from tasks.optional import require


@task(
    name="sim-collect",
    task_run_name="sim-collect-{task_name}-{robot}",
    **cached(code=("umigen.sim",)),
)
def collect_expert(
    task_name: str, robot: str, n: int, seed: int = 0, points: int = 1024, camera_size: int = 84
) -> list[Episode]:
    """``n`` episodes of the scripted expert for ``task_name`` on ``robot``, seeded."""
    collect = require("umigen.sim", "collect_expert_episodes", "sim")
    return collect(task_name, robot, n, seed=seed, points=points, camera_size=camera_size)
