"""The paper's simulation tables as written to ``docs/results/tables.json`` (``umigen experiment tables``).

Layout::

    {"table1": {"<task>": {"W-DP3" | "G-DP3" | "W-IDP3": Cell}},
     "table2": {"<task>": {"Panda" | "UR5e" | "Kinova3" | "IIWA": Cell}},
     "missing": {"table1/<task>/<column>": "<why the cell has no result>"}}

Task names as the simulator spells them (``Lift``, ``CloseDrawer``, ``PickPlaceCan``, ``Stack``,
``NutAssemblySquare``). Table 1 is the success of each observation × policy configuration on the Panda;
Table 2 the W-DP3 policy trained on the Panda, evaluated unchanged on each arm. ``missing`` (an extension
of the issue's layout) names the cells a run tried and could not fill, with the reason.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Table = Literal["table1", "table2"]


class CellSettings(BaseModel):
    """What a cell's result depends on; a re-run skips a recorded cell only while these are unchanged."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    demos: int = Field(ge=1, description="scripted-expert Panda demonstrations trained on")
    preset: str = Field(description="policy preset (umigen.policy.make_config)")
    steps: int = Field(ge=1, description="optimisation steps")
    batch_size: int = Field(ge=1)
    trials: int = Field(ge=1, description="seeded evaluation trials")
    seed: int = Field(description="evaluation seed: trial i resets with seed + i, on every arm")


class Cell(CellSettings):
    """One finished cell: ``successes`` of ``trials``, and how it was made."""

    successes: int = Field(ge=0)
    policy: str = Field(description="the name the policy is registered by (schemas.policy.POLICIES)")
    camera: str = Field(description="the camera whose cloud the policy reads: wrist | front")
    frame: str = Field(description="the frame of that cloud: base | cam")
    train_minutes: float = Field(ge=0, description="wall time of the training, summed over resumed runs")
    machine: str = Field(description="where the policy was trained and evaluated")
    checkpoint: str = Field(description="the evaluated checkpoint folder")
    dataset: str = Field(description="the demonstrations' dataset version, URI@tag")
    finished: str = Field(description="UTC time the cell was recorded, ISO 8601")

    @property
    def settings(self) -> CellSettings:
        return CellSettings.model_validate(self.model_dump(include=set(CellSettings.model_fields)))

    @property
    def rate(self) -> float:
        return self.successes / self.trials


class TablesFile(BaseModel):
    """``tables.json``: the cells recorded so far (module docstring)."""

    model_config = ConfigDict(extra="forbid")

    table1: dict[str, dict[str, Cell]] = {}
    table2: dict[str, dict[str, Cell]] = {}
    missing: dict[str, str] = {}

    def cell(self, table: Table, task: str, column: str) -> Cell | None:
        return getattr(self, table).get(task, {}).get(column)
