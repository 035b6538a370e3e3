"""The ``train-eval`` flow: train a policy on a dataset version, then evaluate a checkpoint in sim."""

from __future__ import annotations

from prefect import flow

from flows import artifacts
from flows.models import TrainEvalParams, TrainEvalResult
from flows.runtime import claim_run
from tasks.caching import bind
from tasks.policy import dataset_fingerprint, evaluate_policy, train_policy, write_report


@flow(name="train-eval", persist_result=False)
def train_eval(params: TrainEvalParams) -> TrainEvalResult:
    """Train (``params.train``) and/or evaluate (``params.evaluate``) the trained or given checkpoint."""
    claim_run()
    checkpoint = params.checkpoint
    if params.train is not None:
        cfg = params.train
        checkpoint = bind(train_policy, params.results)(cfg, dataset_fingerprint(cfg.dataset))
        artifacts.summary(
            "train-summary",
            f"Trained {cfg.policy.type} on {cfg.dataset}",
            {"checkpoint": checkpoint, "steps": cfg.steps, "batch size": cfg.batch_size},
        )
    if params.evaluate is None:
        return TrainEvalResult(checkpoint=str(checkpoint) if checkpoint else None, report_markdown=None)
    if checkpoint is None:
        raise ValueError("evaluate: no checkpoint: give one or train first")
    ev = params.evaluate
    report = bind(evaluate_policy, params.results)(
        checkpoint,
        ev.tasks,
        ev.robots,
        ev.trials,
        ev.seed,
        ev.camera_size,
        ev.workers,
        placements=ev.placements,
        video_dir=None if ev.video is None else str(ev.video.resolve()),
    )
    if ev.out is not None:
        write_report(report, ev.out)
    table = report.to_markdown()
    artifacts.summary(
        "eval-summary",
        f"Evaluated {checkpoint}",
        {"policy": report.policy, "trials per cell": report.trials, "seed": report.seed},
        extra=table,
    )
    return TrainEvalResult(
        checkpoint=str(checkpoint),
        report_markdown=table,
        success_rates={f"{c.task}/{c.robot}": c.rate for c in report.cells},
    )
