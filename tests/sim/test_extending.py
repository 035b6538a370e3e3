"""docs/extending.md's toy task (tests/sim/toy_task.py): a task added as one record builds its
environment and expert, collects a demonstration, and generates from it with its own placement range.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from schemas.episode import Episode
from umigen.sim import TASKS, collect_expert_episodes
from umigen.sim.generation_specs import generation_spec, random_placements
from umigen.sim.parallel import run_jobs
from umigen.sim.spec import SPECS, TaskSpec, generated_tasks

TOY = "tests.sim.toy_task"
ROOT = Path(__file__).resolve().parents[2]


def collect_lift_wide(seed: int) -> Episode:
    """One expert demonstration of the toy task (in a spawned process, which registers it by
    importing its record)."""
    importlib.import_module(TOY)
    return collect_expert_episodes("LiftWide", "Panda", 1, seed=seed, points=256)[0]


@pytest.fixture
def lift_wide() -> Iterator[TaskSpec]:
    """The toy task, registered for one test; ``SPECS`` forgets it afterwards."""
    yield importlib.import_module(TOY).LIFT_WIDE
    SPECS.pop("LiftWide")
    sys.modules.pop(TOY)


@pytest.fixture(scope="module")
def demo() -> Episode:
    return run_jobs(collect_lift_wide, [(0,)], workers=1)[0]


def test_a_task_added_as_one_record_collects_a_demonstration(demo: Episode) -> None:
    assert demo.meta.episode_id == "sim-LiftWide-Panda-s0-0" and demo.meta.success
    assert (demo.meta.task, demo.meta.embodiment) == ("LiftWide", "Panda")
    assert demo.extras["object_poses"].shape == (demo.length, 1, 7)  # the record's one scene object
    assert "LiftWide" not in SPECS  # registered in the collecting process only


def test_its_generation_recipe_places_the_cube_within_its_own_range(
    lift_wide: TaskSpec, demo: Episode
) -> None:
    assert generated_tasks() == ("Lift", "PickPlaceCan", "LiftWide") and "LiftWide" not in TASKS
    offsets = np.array([p["cube"] for p in random_placements("LiftWide", 200, seed=1)])
    assert 0.05 < np.abs(offsets[:, :2]).max() <= 0.10 and not offsets[:, 2].any()  # wider than Lift's
    spec = generation_spec(demo, "runs/lift-wide", [{"cube": list(offsets[0])}], "on")
    assert spec["name"] == "liftwide-vao-on" and [o["name"] for o in spec["objects"]] == ["cube"]
    assert [s["kind"] for s in spec["stages"]] == ["motion", "skill"] and spec["vao"]["enabled"]


def test_the_guide_shows_the_toy_task_as_it_is_and_counts_its_lines() -> None:
    guide = (ROOT / "docs" / "extending.md").read_text()
    source = (ROOT / "tests" / "sim" / "toy_task.py").read_text()
    assert source in guide and f"{len(source.splitlines())} lines" in guide
