"""Flow parameters and results: pydantic models, so deployments and the UI see typed, validated fields."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from schemas.bounds import MAX_IMAGE_PX, MAX_POINTS, MAX_VOXEL_M
from schemas.placement import Placement
from schemas.policy import PolicyName, TrainConfig
from schemas.spatial import SpatialConfig
from tasks import tables

DEFAULT_WORK_DIR = Path("runs/example")


class _Params(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    results: Path | None = Field(
        default=None, description="cached task results (default: $UMIGEN_RESULTS_DIR or ~/.umigen/results)"
    )


class CollectParams(_Params):
    """Ingest session folders into one dataset commit."""

    sessions: list[Path] = Field(min_length=1)
    out: str = Field(min_length=1, description="dataset URI: a folder or s3://bucket/prefix")
    calibration: Path | None = Field(default=None, description="overrides each session's calibration.yaml")
    tag: str | None = None
    points: int = Field(default=4096, gt=0, le=MAX_POINTS)
    voxel_m: float = Field(default=0.004, ge=0, le=MAX_VOXEL_M, allow_inf_nan=False)
    emit_events: bool = Field(default=True, description="emit umigen.session.collected per session")
    allow_unhealthy: bool = Field(default=False, description="ingest sessions whose health check fails")


class CollectResult(BaseModel):
    flow_run_id: str
    dataset: str
    version: int
    tag: str | None
    episode_ids: list[str]
    sessions: list[str]
    written: int
    notes: list[str] = Field(default_factory=list, description="cut-short sessions, health overridden")


class GenerateParams(_Params):
    """Generate from one or more specs into ONE dataset commit."""

    specs: list[Path] = Field(min_length=1)
    out: str = Field(min_length=1, description="dataset URI: a folder or s3://bucket/prefix")
    tag: str | None = Field(default=None, description="default: <spec names>-<hash of the inputs>")
    min_episodes_per_task: int = Field(
        default=8,
        ge=1,
        description="group placements with few perturbations into tasks of this many episodes",
    )
    pictures: bool = Field(default=True, description="attach source-vs-generated pictures to the run")


class GenerateResult(BaseModel):
    """What a generation run did (``episodes`` generated now: ``written`` + ``unchanged``; ``deleted``:
    the specs' earlier episodes they no longer generate) and what the version holds: ``held``
    episodes, ``by_spec`` of them per spec name (``NO_SPEC``: recorded, or not naming their spec)."""

    flow_run_id: str
    dataset: str
    version: int
    tag: str | None
    episodes: int
    written: int
    unchanged: int
    branches: int
    cached_branches: int
    commit_cached: bool
    deleted: int = 0
    held: int = 0
    by_spec: dict[str, int] = Field(default_factory=dict)

    def holds(self) -> str:
        """``36 episodes (kiwi 36)``: what the version holds, by spec."""
        return f"{self.held} episodes ({', '.join(f'{k} {n}' for k, n in self.by_spec.items())})"


NO_SPEC = "(no spec)"


class AnnotateParams(_Params):
    """Write the annotation of a spec's source episodes as an editable file."""

    spec: Path
    out: Path = Field(description="the AnnotationSet JSON to write (a spec's annotation: {file: ...})")


class AnnotateResult(BaseModel):
    flow_run_id: str
    spec: str
    path: str
    episodes: int


class RegenerateParams(_Params):
    """Generate into ``out`` from every episode of ``recorded`` with the spec ``template`` (its source
    replaced). Two datasets: recorded and generated clouds differ in points per frame."""

    template: Path
    recorded: str = Field(min_length=1, description="dataset of ingested sessions")
    out: str = Field(min_length=1, description="dataset of generated episodes")


class EvalParams(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    tasks: list[str] = Field(min_length=1)
    robots: list[str] = Field(min_length=1)
    trials: int = Field(default=30, ge=1)
    seed: int = 0
    camera_size: int = Field(default=84, ge=8)
    workers: int | None = Field(default=None, ge=1)
    placements: list[Placement] = Field(default_factory=list, description="trials per placement (eval)")
    out: Path | None = Field(default=None, description="folder of eval_report.json and eval_report.md")
    video: Path | None = Field(default=None, description="folder of one rollout video per trial")


class TrainSettings(BaseModel):
    """What the pipeline trains: a policy preset of ``umigen.policy.make_config`` and the run length."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    policy: PolicyName = "dp3"
    preset: str = "cpu"
    steps: int = Field(default=3000, ge=1)
    batch_size: int = Field(default=128, ge=1)
    seed: int = 42


class TrainEvalParams(_Params):
    """Train (if ``train``) and evaluate (if ``evaluate``) a checkpoint (trained, or ``checkpoint``)."""

    train: TrainConfig | None = None
    checkpoint: Path | None = None
    evaluate: EvalParams | None = None


class TrainEvalResult(BaseModel):
    checkpoint: str | None
    report_markdown: str | None
    success_rates: dict[str, float] = {}


class SimCollectParams(_Params):
    task: str
    robot: str
    n: int = Field(ge=1)
    out: str = Field(min_length=1)
    seed: int = 0
    points: int = Field(default=1024, gt=0, le=MAX_POINTS)
    camera_size: int = Field(default=84, ge=8, le=MAX_IMAGE_PX)
    tag: str | None = None


class PipelineParams(_Params):
    """End to end: sessions (default: the bundled example) → ingest → generate → materialise
    [→ train → evaluate]."""

    sessions: list[Path] | None = Field(default=None, description="default: make the bundled example")
    spec: Path | None = Field(
        default=None, description="spec applied to every session (required with sessions; its source is set)"
    )
    work_dir: Path = DEFAULT_WORK_DIR
    out: str | None = Field(default=None, description="generated dataset URI (default: work_dir)")
    recorded: str | None = Field(
        default=None, description="ingested sessions' dataset (default: work_dir/recorded)"
    )
    n_demos: int = Field(default=3, ge=1)
    runner: Literal["thread", "dask"] = "thread"
    address: str | None = None
    workers: int | None = Field(default=None, ge=1)
    train: TrainSettings | None = None
    evaluate: EvalParams | None = None

    @property
    def dataset(self) -> str:
        return self.out or str(self.work_dir)

    @property
    def recorded_dataset(self) -> str:
        return self.recorded or str(self.work_dir / "recorded")


class PipelineResult(BaseModel):
    collected: CollectResult
    generated: GenerateResult
    trained: TrainEvalResult | None = None


class TablesParams(_Params):
    """The paper's Tables 1 and 2 (``flows.tables``): which cells, and how each is trained and evaluated."""

    tasks: list[str] = Field(default_factory=lambda: list(tables.TASKS), min_length=1)
    configs: list[str] = Field(
        default_factory=lambda: list(tables.CONFIGS), min_length=1, description="Table 1's columns to fill"
    )
    arms: list[str] = Field(
        default_factory=lambda: [a for a in tables.ARMS if a != tables.TRAINED_ON],
        description="Table 2's arms besides the Panda (W-DP3 evaluated unchanged); none: Table 1 only",
    )
    demos: int | None = Field(default=None, ge=1, description="demos per task (default: the paper's)")
    preset: str = "cpu"
    steps: int = Field(default=2500, ge=1, description="training steps of every policy")
    batch_size: int = Field(default=64, ge=1)
    trials: int = Field(default=30, ge=1)
    seed: int = Field(default=0, description="evaluation seed (trial i resets with seed + i)")
    train_seed: int = 42
    points: int = Field(default=1024, gt=0, description="points per collected cloud")
    threads: int = Field(default=1, ge=1, description="torch threads of each training")
    workers: int = Field(default=1, ge=1, description="evaluation processes")
    checkpoint_every: int = Field(default=500, ge=1)
    device: str = "cpu"
    machine: str | None = Field(default=None, description="where it runs (default: this CPU's model)")
    work_dir: Path = Path("runs/tables")
    out: Path = Field(default=Path("docs/results"), description="folder of tables.json and tables.md")

    @field_validator("tasks", "configs", "arms")
    @classmethod
    def _known(cls, names: list[str], info: ValidationInfo) -> list[str]:
        known = {
            "tasks": tables.TASKS,
            "configs": tuple(tables.CONFIGS),
            "arms": tuple(a for a in tables.ARMS if a != tables.TRAINED_ON),
        }[str(info.field_name)]
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(f"expected some of {', '.join(known)}, got {', '.join(unknown)}")
        return names


class TablesResult(BaseModel):
    recorded: list[str] = Field(description="cells written by this run (table/task/column)")
    skipped: list[str] = Field(description="cells already recorded with the same settings")
    failed: dict[str, str] = Field(description="cells this run could not fill, with the reason")
    markdown: str = Field(description="path of tables.md")


class SpatialParams(_Params):
    """The spatial experiment of one task (``flows.spatial``): its config, where it works and reports."""

    config: SpatialConfig
    work_dir: Path = Field(default=Path("runs/spatial"), description="datasets, specs and checkpoints")
    out: Path = Field(default=Path("docs/results"), description="folder of spatial_<task>.{json,md,png}")
    machine: str | None = Field(default=None, description="where it runs (default: this CPU's model)")
    commands: list[str] = Field(default_factory=list, description="the command lines, for the report")


class SpatialResult(BaseModel):
    json_path: str
    markdown: str
    heatmap: str
