"""Train a 3D diffusion policy on a dataset version and evaluate a checkpoint in simulation.

Thin wrappers over ``umigen.policy.train`` and ``umigen.policy.evaluate``, imported when first run (a
missing ``policy`` extra is an ``UnavailableError`` error, never a silent skip). Training is keyed by its
config and the content hashes of the dataset version it reads, and reused only while its final
checkpoint exists; evaluation by the checkpoint folder's content and the trial settings.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, get_args

from prefect import task
from pydantic import ValidationError

from schemas import InputError
from schemas.placement import Placement
from schemas.policy import Camera, EvalReport, Frame, OptimizerConfig, Preset, TrainConfig, policy_names
from storage.location import storage_options
from storage.read import DatasetRef, open_episodes, open_version
from tasks.caching import cached, fingerprint
from tasks.optional import require
from tasks.progress import report

PRESETS, CAMERAS, FRAMES = get_args(Preset), get_args(Camera), get_args(Frame)


def dataset_fingerprint(ref: str) -> str:
    """Content hash of the dataset version ``ref`` (``URI``, ``URI@version`` or ``URI@tag``)."""
    t = open_episodes(ref).to_table(columns=["episode_id", "content_hash"])
    return fingerprint(sorted(zip(t["episode_id"].to_pylist(), t["content_hash"].to_pylist(), strict=True)))


def train_config(
    dataset: str,
    out_dir: Path,
    policy: str = "dp3",
    preset: str = "cpu",
    *,
    obs: str = "wrist",
    frame: str | None = None,
    lr: float | None = None,
    **fields: Any,
) -> TrainConfig:
    """A ``TrainConfig`` of ``policy``'s ``preset`` (``umigen.policy.make_config``) on the ``obs``
    camera's cloud in ``frame`` (default: the policy's own, DP3 base and iDP3 cam), other fields given."""
    make_config = require("umigen.policy", "make_config", "policy")
    choices = {"--policy": (policy, policy_names()), "--preset": (preset, PRESETS), "--obs": (obs, CAMERAS)}
    choices["--frame"] = (frame or "base", FRAMES)
    for option, (value, allowed) in choices.items():
        if value not in allowed:
            raise InputError("<command line>", option, f"expected one of {', '.join(allowed)}, got {value!r}")
    views = {"camera": obs, **({"frame": frame} if frame is not None else {})}
    optimizer = {"optimizer": OptimizerConfig(lr=lr)} if lr is not None else {}
    try:
        return TrainConfig(
            dataset=dataset,
            out_dir=out_dir,
            policy=make_config(policy, preset, **views),
            **optimizer,
            **fields,
        )
    except ValidationError as err:
        raise InputError.from_validation("<command line>", err) from None


def final_checkpoint(config: TrainConfig) -> Path:
    return config.out_dir / "checkpoints" / f"{config.steps:06d}"


def training_minutes(checkpoint: Path) -> float:
    """Wall minutes of the training that reached ``checkpoint``, summed over resumed runs."""
    return require("umigen.policy.checkpoint", "training_wall_s", "policy")(checkpoint) / 60.0


def _trained(inputs: dict[str, Any]) -> bool:
    return final_checkpoint(inputs["config"]).is_dir()


def pinned(dataset: str) -> str:
    """``URI@<number>`` of the version ``dataset`` reads: ``URI`` and ``URI@latest`` become the latest
    complete version (the policy's reader opens the frames table by itself, and would read the newest
    frames even without their episodes); a number or tag is kept."""
    ref = DatasetRef.parse(dataset)
    return dataset if ref.version is not None else f"{ref.uri}@{open_version(ref).number}"


@task(name="train", **cached(holds=_trained))
def train_policy(config: TrainConfig, data: str) -> Path:
    """Train per ``config`` (``data``: ``dataset_fingerprint(config.dataset)``, for the key) on the
    version it names (``pinned``), reading an object-store dataset with storage's options; returns the
    final checkpoint folder."""
    train = require("umigen.policy", "train", "policy")
    config = config.model_copy(update={"dataset": pinned(config.dataset)})
    return Path(train(config, storage_options(DatasetRef.parse(config.dataset).uri)))


def write_report(report: EvalReport, out_dir: Path) -> Path:
    """``eval_report.json`` and ``eval_report.md`` of ``report`` in ``out_dir`` (made if missing)."""
    return Path(require("umigen.policy.report", "write_report", "policy")(report, out_dir))


def _videos_there(inputs: dict[str, Any]) -> bool:
    video_dir = inputs.get("video_dir")
    return video_dir is None or any(Path(video_dir).glob("*.mp4"))


@task(
    name="evaluate",
    task_run_name="evaluate-{checkpoint.name}",
    **cached(exclude=("workers",), holds=_videos_there),
)
def evaluate_policy(
    checkpoint: Path,
    tasks: list[str],
    robots: list[str],
    trials: int,
    seed: int = 0,
    camera_size: int = 84,
    workers: int | None = None,
    placements: list[Placement] | None = None,
    video_dir: str | None = None,
) -> EvalReport:
    """Success counts of ``checkpoint`` per task × robot (× placement) over ``trials`` seeded rollouts,
    each finished trial reported as progress (``eval``); with ``video_dir``, a video of each (reused
    from the cache only while videos are there)."""
    evaluate = require("umigen.policy", "evaluate", "policy")
    return evaluate(
        checkpoint,
        tasks,
        robots,
        trials,
        seed,
        workers=workers,
        camera_size=camera_size,
        placements=placements or (),
        on_trial=lambda done, total: report("eval", done, total),
        video_dir=None if video_dir is None else Path(video_dir),
    )
