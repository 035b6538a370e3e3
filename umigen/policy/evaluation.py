"""``evaluate(checkpoint, task, robots, trials, seed) -> EvalReport``: seeded rollouts in simulation.

Trial ``i`` of every task × arm resets its environment with seed ``seed + i`` (the same scenes on every
arm and for every checkpoint: ``umigen.sim.SimEnv`` draws a reset's scene apart from the arm's joint
noise) and samples the policy's noise from its own seeded generator, so a report
does not depend on how trials are spread over processes. Each (task, arm) is split into contiguous
trial chunks; each chunk runs in its own process (multiprocessing *spawn*: MuJoCo rendering and Lance
are not fork-safe) with one torch thread, the processes spread over the cores. The policy is loaded
once per process.
"""

from __future__ import annotations

import math
import os
import time
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import torch

from schemas.policy import EvalCell, EvalReport
from umigen.policy.checkpoint import load_policy, read_policy_file, resolve_checkpoint
from umigen.policy.common.diffusion import Diffusion3DPolicy
from umigen.policy.constants import CONFIG_FILE
from umigen.policy.factory import make_processor
from umigen.policy.report import write_report
from umigen.policy.rollout import Env, ObservationWindow, actor, observed_points, rollout

EnvFactory = Callable[..., Env]  # (task, robot, *, points, camera_size, seed, views) -> Env
Job = tuple[str, str, list[int]]  # task, robot, trial indices


@dataclass
class _Worker:
    """What a worker process loads once (``_init_worker``) and each of its jobs uses."""

    policy: Diffusion3DPolicy
    env_factory: EnvFactory


_worker: list[_Worker] = []  # one, in a worker process


def _sim_env() -> EnvFactory:
    from umigen.sim import SimEnv

    return SimEnv


def trial_seed(seed: int, task: str, robot: str, trial: int) -> int:
    """The policy-noise seed of one trial, independent of scheduling."""
    words = [seed, trial, zlib.crc32(task.encode()), zlib.crc32(robot.encode())]
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def run_job(
    policy: Diffusion3DPolicy, env_factory: EnvFactory, job: Job, seed: int, camera_size: int
) -> list[tuple[bool, int]]:
    """The trials of one job on one freshly made environment: (success, steps) per trial."""
    task, robot, trials = job
    config = policy.config
    views = (config.points.camera,)  # render only the camera the policy reads
    env = env_factory(
        task, robot, points=observed_points(config), camera_size=camera_size, seed=seed, views=views
    )
    window = ObservationWindow(config, make_processor(config))
    generator = torch.Generator()
    act = actor(policy, generator)
    results = []
    try:
        for trial in trials:
            generator.manual_seed(trial_seed(seed, task, robot, trial))
            results.append(rollout(env, act, window, seed + trial))
    finally:
        env.close()
    return results


def _init_worker(checkpoint: str, env_factory: EnvFactory | None, inference_steps: int | None) -> None:
    torch.set_num_threads(1)
    _worker[:] = [_Worker(load_policy(checkpoint, inference_steps), env_factory or _sim_env())]


def _worker_job(job: Job, seed: int, camera_size: int) -> list[tuple[bool, int]]:
    (worker,) = _worker
    return run_job(worker.policy, worker.env_factory, job, seed, camera_size)


def plan_jobs(tasks: Sequence[str], robots: Sequence[str], trials: int, workers: int) -> list[Job]:
    """Every (task, robot) split into ``ceil(workers / pairs)`` contiguous trial chunks (at most one
    chunk per trial)."""
    pairs = [(t, r) for t in tasks for r in robots]
    chunks = min(trials, max(1, math.ceil(workers / len(pairs))))
    return [
        (task, robot, part.tolist())
        for task, robot in pairs
        for part in np.array_split(np.arange(trials), chunks)
    ]


def _run_jobs(
    directory: Path, jobs: list[Job], workers: int, options: tuple[int, int, EnvFactory | None, int | None]
) -> list[list[tuple[bool, int]]]:
    """Every job's (success, steps) per trial, in this process (``workers == 1``) or spawned ones."""
    seed, camera_size, env_factory, inference_steps = options
    if workers == 1:
        policy = load_policy(directory, inference_steps)
        factory = env_factory or _sim_env()
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return [run_job(policy, factory, job, seed, camera_size) for job in jobs]
        finally:
            torch.set_num_threads(threads)
    with ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=get_context("spawn"),
        initializer=_init_worker,
        initargs=(str(directory), env_factory, inference_steps),
    ) as pool:
        futures = [pool.submit(_worker_job, job, seed, camera_size) for job in jobs]
        return [f.result() for f in futures]


def _cell(
    task: str, robot: str, trials: int, jobs: list[Job], outcomes: list[list[tuple[bool, int]]]
) -> EvalCell:
    results = [
        res for job, out in zip(jobs, outcomes, strict=True) if job[:2] == (task, robot) for res in out
    ]
    successes = sum(ok for ok, _ in results)
    return EvalCell(task=task, robot=robot, successes=successes, trials=trials, steps=[n for _, n in results])


def evaluate(
    checkpoint: str | Path,
    task: str | Sequence[str],
    robots: Sequence[str],
    trials: int = 30,
    seed: int = 0,
    *,
    workers: int | None = None,
    camera_size: int = 84,
    out_dir: Path | None = None,
    env_factory: EnvFactory | None = None,
    num_inference_steps: int | None = None,
) -> EvalReport:
    """Success counts of ``checkpoint`` over ``trials`` seeded trials per task × robot.

    ``workers``: processes (default: one per CPU core; ``1`` runs in this process). Rollouts use one
    torch thread (batch-1 inference is latency-bound: more threads only wait on each other).
    ``env_factory`` defaults to ``umigen.sim.SimEnv``; it must be importable by name for ``workers > 1``.
    With ``out_dir`` the report is also written as ``eval_report.json`` and ``eval_report.md``.
    ``num_inference_steps`` overrides the checkpoint's number of DDIM steps.
    """
    tasks = [task] if isinstance(task, str) else list(task)
    if trials < 1 or not tasks or not robots:
        raise ValueError("evaluate needs at least one task, one robot and one trial")
    directory = resolve_checkpoint(checkpoint)
    workers = workers or os.cpu_count() or 1
    jobs = plan_jobs(tasks, robots, trials, workers)
    start = time.perf_counter()
    outcomes = _run_jobs(directory, jobs, workers, (seed, camera_size, env_factory, num_inference_steps))
    report = EvalReport(
        checkpoint=str(directory),
        policy=read_policy_file(directory / CONFIG_FILE).policy.type,
        seed=seed,
        trials=trials,
        tasks=tasks,
        robots=list(robots),
        cells=[_cell(t, r, trials, jobs, outcomes) for t in tasks for r in robots],
        wall_s=time.perf_counter() - start,
    )
    if out_dir is not None:
        write_report(report, out_dir)
    return report
