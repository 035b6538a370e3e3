"""Limits a policy's targets are held to on a real (or simulated) arm (``umigen deploy``)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from schemas.calibration import wrap_matrices
from schemas.transform import Transform


class RobotLimits(BaseModel):
    """Every target sent to the arm: its TCP inside ``workspace_m`` (base frame, [min, max] corners), at
    most ``max_speed_m_s`` and ``max_rotation_deg_s`` from the measured pose over one control period
    (``1 / control_hz`` s)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    workspace_m: tuple[tuple[float, float, float], tuple[float, float, float]]
    max_speed_m_s: float = Field(default=0.25, gt=0)
    max_rotation_deg_s: float = Field(default=90.0, gt=0)
    control_hz: float = Field(default=10.0, gt=0)

    @model_validator(mode="after")
    def _box(self) -> RobotLimits:
        lo, hi = self.workspace_m
        if any(a >= b for a, b in zip(lo, hi, strict=True)):
            raise ValueError(
                f"workspace_m: min corner {list(lo)} must lie below max corner {list(hi)} on every axis"
            )
        return self

    @property
    def period_s(self) -> float:
        return 1.0 / self.control_hz


class RobotBase(BaseModel):
    """``robot_base.yaml``: the arm's own base frame in the policy's base frame (``T_base_robot``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    T_base_robot: Transform

    @model_validator(mode="before")
    @classmethod
    def _wrap_matrix(cls, data: object) -> object:
        return wrap_matrices(data, ("T_base_robot",))
