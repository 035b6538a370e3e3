"""Scripted experts, one per task, driven by privileged object poses (``make_expert(task, robot)``).

Each task's record (``umigen.sim.spec.TaskSpec.expert``) names its expert: a function ``(robot) ->
Expert`` giving a fresh expert for one episode on that arm (only the Square expert adapts to the arm).
"""

from __future__ import annotations

from umigen.sim.experts.base import Expert
from umigen.sim.spec import resolve, task_spec


def make_expert(task: str, robot: str) -> Expert:
    """A fresh expert for one episode of ``task`` on ``robot``."""
    return resolve(task_spec(task).expert)(robot)


__all__ = ["Expert", "make_expert"]
