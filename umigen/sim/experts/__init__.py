"""Scripted experts, one per task, driven by privileged object poses (``make_expert(task, robot)``)."""

from __future__ import annotations

from collections.abc import Callable

from umigen.sim.experts.base import Expert
from umigen.sim.experts.can import can_expert
from umigen.sim.experts.drawer import drawer_expert
from umigen.sim.experts.lift import lift_expert
from umigen.sim.experts.square import square_expert
from umigen.sim.experts.stack import stack_expert

_EXPERTS: dict[str, Callable[[], Expert]] = {
    "Lift": lift_expert,
    "Stack": stack_expert,
    "PickPlaceCan": can_expert,
    "CloseDrawer": drawer_expert,
}


def make_expert(task: str, robot: str) -> Expert:
    """A fresh expert for one episode of ``task`` on ``robot`` (only the Square expert adapts to the arm)."""
    if task == "NutAssemblySquare":
        return square_expert(robot)
    if task not in _EXPERTS:
        raise ValueError(f"no expert for task {task!r}")
    return _EXPERTS[task]()


__all__ = ["Expert", "make_expert"]
