"""The spatial-generalisation experiment (``umigen experiment spatial``): its config file and its report.

Config (``experiments/spatial/<task>.yaml``; xy in the base frame, m, of the task's placed object)::

    task: Lift
    sources: [[0.0, 0.0], [0.02, -0.02], [-0.02, 0.02]]     # scripted-expert Panda source demos
    points: [[-0.1, -0.1], [0.1, 0.1], ...]                  # evaluated points (corners, edges, ...)
    perturbation: {count: 9, spacing_m: 0.015}               # the 3 × 3 grid generated around each point
    evaluation: {trials: 10, radius_m: 0.015, random_trials: 30, arms: [UR5e, Kinova3, IIWA]}
    train: {preset: cpu, steps: 4000, batch_size: 64, checkpoint_every: 500}
    seed: 0

Report (``docs/results/spatial_<task>.json``): per evaluated point its ``xy`` and each policy's counts,
the same over random placements of the whole region, and the VAO-on policy on the other arms::

    {"task": "Lift", "points": [{"xy": [x, y], "vao_on": {"successes": k, "trials": n}, "vao_off": ...,
     "source_only": ..., "oracle": ...}, ...], "random": {"vao_on": ..., ...},
     "arms": {"UR5e": {"points": [{"xy": [x, y], "successes": k, "trials": n}, ...]}, ...}, ...}

besides each dataset's observation fidelity, the commands, commit, machine and wall times.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from schemas.placement import XY

POLICIES = ("vao_on", "vao_off", "source_only", "oracle")
"""The four policies: trained on generated demos with VAO on / off, on the sources alone, and on as many
scripted-expert demos as generated, at the same placements."""
Policy = Literal["vao_on", "vao_off", "source_only", "oracle"]
GRID_OFFSETS = (-1, 0, 1)
"""The 3 × 3 grid around each evaluated point, in units of ``perturbation.spacing_m``."""


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class PerturbationConfig(_Strict):
    count: Literal[1, 9] = Field(default=9, description="9: the 3 × 3 grid around each point; 1: the point")
    spacing_m: float = Field(default=0.015, gt=0, le=0.05, description="3 × 3 grid spacing (m)")


class EvaluationConfig(_Strict):
    trials: int = Field(default=10, ge=1, description="trials per evaluated point")
    radius_m: float = Field(default=0.015, ge=0, le=0.05, description="each trial within ± this of its point")
    random_trials: int = Field(default=30, ge=0, description="trials placed at random over the whole region")
    arms: list[Literal["UR5e", "Kinova3", "IIWA"]] = Field(
        default_factory=lambda: ["UR5e", "Kinova3", "IIWA"],
        description="arms the Panda-trained VAO-on policy is also evaluated on, at the points",
    )
    workers: int = Field(default=1, ge=1, description="evaluation processes")


class TrainingConfig(_Strict):
    preset: str = "cpu"
    steps: int = Field(default=4000, ge=1)
    batch_size: int = Field(default=64, ge=1)
    seed: int = 42
    checkpoint_every: int = Field(default=500, ge=1, description="resume points of an interrupted training")
    log_every: int = Field(default=100, ge=1, description="train_log.jsonl lines")
    threads: int = Field(default=1, ge=1, description="torch threads")
    lanes: int = Field(default=2, ge=1, description="trainings side by side, each in a process of its own")
    device: str = Field(default="cpu", pattern=r"^(cpu|cuda(:\d+)?)$")


class SpatialConfig(_Strict):
    """One task's experiment (module docstring)."""

    task: str
    sources: list[XY] = Field(min_length=1)
    points: list[XY] = Field(min_length=1)
    perturbation: PerturbationConfig = PerturbationConfig()
    evaluation: EvaluationConfig = EvaluationConfig()
    train: TrainingConfig = TrainingConfig()
    cloud_points: int = Field(default=1024, gt=0, le=8192, description="points per wrist cloud")
    fidelity_episodes: int = Field(default=8, ge=0, description="generated episodes replayed per dataset")
    seed: int = Field(default=0, description="collection and evaluation seed")

    @model_validator(mode="after")
    def _distinct(self) -> SpatialConfig:
        for name in ("sources", "points"):
            xy = getattr(self, name)
            if len(set(xy)) != len(xy):
                raise ValueError(f"{name}: the same point twice")
        return self

    def generated_xy(self) -> list[XY]:
        """Every evaluated point's 3 × 3 grid (or the point alone), point-major: where each source is
        generated at."""
        s = self.perturbation.spacing_m
        grid = GRID_OFFSETS if self.perturbation.count == 9 else (0,)
        return [(x + i * s, y + j * s) for x, y in self.points for i in grid for j in grid]


class Counts(_Strict):
    successes: int = Field(ge=0)
    trials: int = Field(ge=0)

    @property
    def rate(self) -> float:
        return self.successes / self.trials if self.trials else float("nan")


class PointResult(_Strict):
    """One evaluated point: each policy's counts there (the policies evaluated so far)."""

    xy: XY
    vao_on: Counts | None = None
    vao_off: Counts | None = None
    source_only: Counts | None = None
    oracle: Counts | None = None


class ArmPoint(Counts):
    xy: XY


class ArmResult(_Strict):
    points: list[ArmPoint]


class RandomResult(_Strict):
    vao_on: Counts | None = None
    vao_off: Counts | None = None
    source_only: Counts | None = None
    oracle: Counts | None = None


class Fidelity(_Strict):
    """A dataset's generated episodes replayed (``umigen.sim.replay``): the mean symmetric nearest-neighbour
    distance of their wrist clouds to the rendered ones, the share of their points the camera could not
    see, over ``episodes`` replayed episodes, and how many of those replays succeeded."""

    episodes: int = Field(ge=0)
    nn_mm: float
    unseen_share: float
    replay_successes: int = Field(ge=0)


class DatasetInfo(_Strict):
    dataset: str = Field(description="URI@version")
    episodes: int = Field(ge=0)
    fidelity: Fidelity | None = None


class StageTime(_Strict):
    stage: str
    minutes: float = Field(ge=0)


class SpatialReport(_Strict):
    """``spatial_<task>.json`` (module docstring)."""

    task: str
    region: dict[str, XY] = Field(description="the placed object's region: xy_min, xy_max")
    placed_object: str
    sources: list[XY]
    points: list[PointResult]
    random: RandomResult
    arms: dict[str, ArmResult] = {}
    datasets: dict[str, DatasetInfo] = {}
    config: SpatialConfig
    commands: list[str] = []
    commit: str = ""
    machine: str = ""
    wall_minutes: list[StageTime] = Field(default=[], description="this run's stages (cached ones are quick)")
    train_minutes: dict[str, float] = Field(default={}, description="each training, over resumed runs")
    finished: str = ""
