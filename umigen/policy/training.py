"""``train(config) -> checkpoint dir``: DP3 / iDP3 from a Lance dataset version, with EMA, periodic
checkpoints and exact resume; each checkpoint records the wall time training took to reach it.

Every step's batch and diffusion noise are pure functions of ``(seed, step)`` and the learning rate a
function of ``step``, so a run resumed from a checkpoint continues exactly as the uninterrupted run
would. Progress goes to a rich progress bar and ``<out_dir>/train_log.jsonl`` (one line per
``log_every`` steps: step, mean loss, lr, steps/s). ``device`` may be ``cuda`` for the published
presets; checkpoints are written from CPU copies and load on any device.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from schemas import InputError
from schemas.policy import OptimizerConfig, TrainConfig
from umigen.policy.checkpoint import (
    last_checkpoint,
    load_training_state,
    read_policy_file,
    save_checkpoint,
    training_wall_s,
)
from umigen.policy.common.diffusion import Diffusion3DPolicy
from umigen.policy.common.ema import EMA
from umigen.policy.constants import CONFIG_FILE, PRETRAINED_DIR, TRAIN_LOG_FILE
from umigen.policy.data import TrainingData
from umigen.policy.factory import make_policy, make_processor
from umigen.policy.runtime import malloc_tuned, release_freed_memory

log = logging.getLogger(__name__)


def learning_rate(step: int, total: int, config: OptimizerConfig) -> float:
    """Linear warm-up over ``warmup_steps``, then cosine decay to 0 at ``total``."""
    if step < config.warmup_steps:
        return config.lr * (step + 1) / config.warmup_steps
    progress = (step - config.warmup_steps) / max(1, total - config.warmup_steps)
    return config.lr * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def step_seed(seed: int, step: int) -> int:
    return int(np.random.SeedSequence([seed, step]).generate_state(1)[0])


def _with_source_points(config: TrainConfig, source_points: int) -> TrainConfig:
    points = config.policy.points.model_copy(update={"source_points": source_points})
    return config.model_copy(update={"policy": config.policy.model_copy(update={"points": points})})


def _resume_from(config: TrainConfig) -> Path | None:
    last = last_checkpoint(config.out_dir)
    if last is None:
        return None
    if not config.resume:
        raise InputError(
            config.out_dir, "resume", "out_dir already holds checkpoints: resume or pick a new out_dir"
        )
    saved = read_policy_file(last / PRETRAINED_DIR / CONFIG_FILE).policy
    if saved != config.policy:
        raise InputError(
            last / PRETRAINED_DIR / CONFIG_FILE, "policy", "differs from this run's policy config"
        )
    return last


def to_device(batch: dict, device: str) -> dict:
    """The batch's tensors (nested dicts) on ``device``."""
    return {k: to_device(v, device) if isinstance(v, dict) else v.to(device) for k, v in batch.items()}


def prefetched(make: Callable[[int], dict], steps: range) -> Iterator[dict]:
    """``make(step)`` for every step in order, each built in a background thread while the previous
    step trains (Lance reads and numpy release the GIL), so loading overlaps compute."""
    if not steps:
        return
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = pool.submit(make, steps[0])
        for step in steps:
            batch = pending.result()
            if step + 1 < steps.stop:
                pending = pool.submit(make, step + 1)
            yield batch


def _progress(enabled: bool) -> Progress:
    """The training bar, on stderr (stdout stays for results)."""
    return Progress(
        TextColumn("train"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("loss {task.fields[loss]:.4f}"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        disable=not enabled,
    )


def make_optimizer(policy: torch.nn.Module, c: OptimizerConfig) -> torch.optim.AdamW:
    """AdamW as one fused kernel over all parameters (faster than the per-parameter loop on a CPU:
    ``docs/performance.md``)."""
    return torch.optim.AdamW(
        policy.parameters(), lr=c.lr, betas=c.betas, eps=c.eps, weight_decay=c.weight_decay, fused=True
    )


def train_step(
    policy: Diffusion3DPolicy,
    optimizer: torch.optim.Optimizer,
    batch: dict,
    lr: float,
    generator: torch.Generator,
) -> float:
    for group in optimizer.param_groups:
        group["lr"] = lr
    policy.train()
    loss = policy.compute_loss(batch, generator)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return loss.item()


def train(config: TrainConfig, storage_options: dict[str, str] | None = None) -> Path:
    """Train ``config.policy`` on ``config.dataset`` for ``config.steps`` steps; returns the final
    checkpoint directory (``<out_dir>/checkpoints/<steps:06d>``). ``storage_options``: Lance's
    object-store options for a remote dataset (credentials, endpoint), never saved. Memory freed
    before and by the training goes back to the system (``runtime.release_freed_memory``)."""
    release_freed_memory()
    try:
        return _train(config, storage_options)
    finally:
        release_freed_memory()


def _train(config: TrainConfig, storage_options: dict[str, str] | None) -> Path:
    began = time.perf_counter()
    if config.num_threads:
        torch.set_num_threads(config.num_threads)
    if not malloc_tuned():
        log.info("glibc malloc not tuned: see umigen.policy.runtime for faster CPU steps")
    data = TrainingData(config, make_processor(config.policy), storage_options)
    config = _with_source_points(config, data.source_points)
    config.out_dir.mkdir(parents=True, exist_ok=True)
    checkpoint = _resume_from(config)

    torch.manual_seed(config.seed)
    policy = make_policy(config.policy)
    policy.normalizer.fit(data.limits(config.policy.normalize_points))
    policy.to(config.device)
    ema = EMA(policy, config.ema)
    optimizer = make_optimizer(policy, config.optimizer)
    start = load_training_state(checkpoint, policy, ema, optimizer) if checkpoint else 0
    earlier_s = training_wall_s(checkpoint) if checkpoint else 0.0
    generator = torch.Generator(device=config.device)
    losses: list[float] = []
    tick = time.perf_counter()
    with _progress(config.progress) as bar, (config.out_dir / TRAIN_LOG_FILE).open("a") as log_file:
        task = bar.add_task("train", total=config.steps, completed=start, loss=float("nan"))
        steps = range(start, config.steps)
        batches = prefetched(lambda k: to_device(data.batch(k), config.device), steps)
        for step, batch in zip(steps, batches, strict=True):
            generator.manual_seed(step_seed(config.seed, step))
            lr = learning_rate(step, config.steps, config.optimizer)
            losses.append(train_step(policy, optimizer, batch, lr, generator))
            ema.update()
            done = step + 1
            if done % config.log_every == 0 or done == config.steps:
                now = time.perf_counter()
                rate = len(losses) / (now - tick)
                record = {"step": done, "loss": float(np.mean(losses)), "lr": lr, "steps_per_s": rate}
                log_file.write(json.dumps(record) + "\n")
                log_file.flush()
                bar.update(task, loss=record["loss"])
                losses, tick = [], now
            if done % config.checkpoint_every == 0 or done == config.steps:
                wall_s = earlier_s + time.perf_counter() - began
                checkpoint = save_checkpoint(config.out_dir, done, policy, ema, optimizer, config, wall_s)
            bar.advance(task)
    assert checkpoint is not None  # steps >= 1: saved above, or resumed from a finished run
    return checkpoint
