"""Train a 3D diffusion policy on a dataset version and evaluate a checkpoint in simulation.

Thin wrappers over ``umigen.policy.train`` and ``umigen.policy.evaluate``, imported when first run (a
missing ``policy`` extra is an ``UnavailableError`` error, never a silent skip). Training is keyed by its
config and the content hashes of the dataset version it reads, and reused only while its final
checkpoint exists; evaluation by the checkpoint folder's content and the trial settings.
"""

from __future__ import annotations

import contextlib
import json
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any, get_args

from prefect import task
from pydantic import ValidationError

from schemas import InputError
from schemas.placement import Placement
from schemas.policy import Camera, EvalReport, Frame, OptimizerConfig, Preset, TrainConfig, policy_names
from storage.location import absolute, storage_options
from storage.read import DatasetRef, open_episodes, open_version
from tasks.caching import cached, fingerprint
from tasks.optional import require
from tasks.processes import die_with_parent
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
    """``<absolute URI>@<number>`` of the version ``dataset`` reads, what a checkpoint records: ``URI``
    and ``URI@latest`` become the latest complete version (the policy's reader opens the frames table
    by itself, and would read the newest frames even without their episodes), a tag the version it
    names now, a relative path the absolute one (from the current folder, as a checkpoint written
    before checkpoints recorded absolute URIs is read)."""
    ref = DatasetRef.parse(dataset)
    return f"{absolute(ref.uri)}@{open_version(ref).number}"


RESULT_FIELDS = ("dataset", "episodes", "policy", "steps", "batch_size", "optimizer", "ema", "seed")
"""The TrainConfig fields that change what training computes (not where, how fast or how shown)."""


def _difference(saved: Any, mine: Any, path: str) -> str | None:
    """``path.to.field: saved, this run mine`` for the first leaf that differs, None if none does."""
    if isinstance(saved, dict) and isinstance(mine, dict):
        for key in sorted(saved.keys() | mine.keys()):
            if (found := _difference(saved.get(key), mine.get(key), f"{path}.{key}")) is not None:
                return found
        return None
    return None if saved == mine else f"{path}: {saved}, this run {mine}"


def check_out_dir(config: TrainConfig) -> None:
    """A training ``--out`` that already holds checkpoints is refused unless ``config.resume``, and
    resumed only when its run trained on the same dataset version with the same config: otherwise
    one line names the first field that differs (a saved dataset written as a relative path or a tag,
    by an older checkpoint, is compared as the version it names now)."""
    last = require("umigen.policy.checkpoint", "last_checkpoint", "policy")(config.out_dir)
    if last is None:
        return
    saved = json.loads((last / "pretrained_model" / "train_config.json").read_text())
    with contextlib.suppress(InputError, FileNotFoundError):  # a dataset gone since: named as saved
        saved["dataset"] = pinned(saved["dataset"])
    mine: dict[str, Any] = {**config.model_dump(mode="json"), "dataset": pinned(config.dataset)}
    points = mine["policy"]["points"]
    if points.get("source_points") is None:  # training fills it from the dataset (compared above)
        points["source_points"] = saved.get("policy", {}).get("points", {}).get("source_points")
    differs = next(
        (d for k in RESULT_FIELDS if (d := _difference(saved.get(k), mine.get(k), k)) is not None), None
    )
    if differs is not None:
        option = "--resume" if config.resume else "--out"
        raise InputError(
            config.out_dir, option, f"holds a run of another dataset or config ({differs}): pick a new --out"
        )
    if not config.resume:
        raise InputError(
            config.out_dir,
            "--out",
            f"holds checkpoints of this run (up to {last.name}): --resume continues it",
        )


@task(name="train", **cached(exclude=("isolated",), holds=_trained))
def train_policy(config: TrainConfig, data: str, isolated: bool = False) -> Path:
    """Train per ``config`` (``data``: ``dataset_fingerprint(config.dataset)``, for the key) on the
    version it names (``pinned``), reading an object-store dataset with storage's options; returns the
    final checkpoint folder. ``isolated``: in a spawned process of its own, so trainings submitted side
    by side run in parallel (each its own torch threads, no shared interpreter lock)."""
    train = require("umigen.policy", "train", "policy")
    config = config.model_copy(update={"dataset": pinned(config.dataset)})
    options = storage_options(DatasetRef.parse(config.dataset).uri)
    if not isolated:
        return Path(train(config, options))
    with ProcessPoolExecutor(1, mp_context=get_context("spawn"), initializer=die_with_parent) as pool:
        return Path(pool.submit(train, config, options).result())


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
