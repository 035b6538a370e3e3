"""Collect scripted-expert episodes in simulation (``umigen.sim``, imported when first run), and
generate new ones from them (``generate_from``: stores the sources, as generation reads datasets)."""

from __future__ import annotations

from pathlib import Path

import yaml
from prefect import task

from schemas.episode import Episode
from schemas.placement import Placement
from storage import materialise
from tasks.caching import cached
from tasks.optional import require


@task(
    name="sim-collect",
    task_run_name="sim-collect-{task_name}-{robot}",
    **cached(),
)
def collect_expert(
    task_name: str, robot: str, n: int, seed: int = 0, points: int = 1024, camera_size: int = 84
) -> list[Episode]:
    """``n`` episodes of the scripted expert for ``task_name`` on ``robot``, seeded."""
    collect = require("umigen.sim", "collect_expert_episodes", "sim")
    return collect(task_name, robot, n, seed=seed, points=points, camera_size=camera_size)


@task(
    name="sim-collect-at",
    task_run_name="sim-collect-{task_name}-{robot}-at-{placements_label}",
    **cached(exclude=("placements_label",)),
)
def collect_at(
    task_name: str,
    robot: str,
    placements: list[Placement],
    seed: int = 0,
    points: int = 1024,
    camera_size: int = 84,
    placements_label: str = "",
) -> list[Episode]:
    """One scripted-expert episode of ``task_name`` on ``robot`` per placement, seeded
    (``umigen.sim.collect.collect_at_placements``); ``placements_label`` names the run."""
    collect = require("umigen.sim.collect", "collect_at_placements", "sim")
    return collect(task_name, robot, placements, seed=seed, points=points, camera_size=camera_size)


def generate_from(
    sources: list[Episode],
    work: Path,
    placements: list[dict[str, list[float]]],
    vaos: tuple[str, ...] = ("off", "on"),
) -> list[Episode]:
    """Generated episodes of ``placements`` from each expert episode in ``sources``, once per VAO
    variant in ``vaos`` (``umigen.sim.generation_specs.VAO_VARIANTS``; source-major, then ``vaos``
    order).

    The sources are stored once as a dataset under ``work`` and each spec written there as YAML (what a
    user would keep); every generated episode carries its source's ``object_poses`` and ``joint_pos``
    extras, so it replays on its own (``umigen.sim.replay``).
    """
    from tasks.generate import load_job
    from umigen.sim.generation_specs import REPLAY_EXTRAS, generation_spec

    dataset = work / "sources"
    materialise(str(dataset), sources)
    out = []
    for src in sources:
        for vao in vaos:
            path = work / f"{src.meta.episode_id}-vao-{vao}.yaml"
            path.write_text(yaml.safe_dump(generation_spec(src, str(dataset), placements, vao)))
            for episode in load_job(path).generate(0):
                episode.extras.update({k: src.extras[k] for k in REPLAY_EXTRAS if k in src.extras})
                out.append(episode)
    return out
