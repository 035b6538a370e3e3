"""``evaluate(checkpoint, task, robots, trials, seed) -> EvalReport``: seeded rollouts in simulation.

Trial ``i`` of every task × arm resets its environment with seed ``seed + i`` (the same scenes on every
arm and for every checkpoint: ``umigen.sim.SimEnv`` draws a reset's scene apart from the arm's joint
noise) and samples the policy's noise from its own seeded generator, so a report
does not depend on how trials are spread over processes. Each (task, arm) is split into contiguous
trial chunks; each chunk runs in its own process (multiprocessing *spawn*: MuJoCo rendering and Lance
are not fork-safe) with one torch thread, the processes spread over the cores. The policy is loaded
once per process.

With ``placements`` (``schemas.placement``; simulator tasks with a placement region) every task × arm
runs its trials at each placement (``umigen.sim.placement.PlacedEnv``: trial ``i`` resets with seed
``seed + i`` at every placement, then puts the task's placed object within the placement's radius,
drawn from the trial's seed), reported per placement. ``on_trial(done, total)`` hears of every
finished trial, from whichever process ran it; with ``video_dir`` each trial's rollout is written there
as an MP4 of the front camera beside the policy's camera (``<task>-<arm>[-p<k>]-trial<i>-<outcome>.mp4``).
"""

from __future__ import annotations

import math
import os
import time
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from schemas.placement import Placement
from schemas.policy import EvalCell, EvalReport
from umigen.policy.checkpoint import load_policy, read_policy_file, resolve_checkpoint
from umigen.policy.common.diffusion import Diffusion3DPolicy
from umigen.policy.constants import CONFIG_FILE
from umigen.policy.factory import make_processor
from umigen.policy.report import write_report
from umigen.policy.rollout import Env, ObservationWindow, actor, observed_points, rollout

EnvFactory = Callable[..., Env]  # (task, robot, *, points, camera_size, seed, views) -> Env
OnTrial = Callable[[int, int], None]  # (trials done, trials in all)
VIDEO_FPS = 20


class Job(NamedTuple):
    """Trials ``trials`` of ``task`` on ``robot``, at ``placement`` (an index into the placements)."""

    task: str
    robot: str
    trials: list[int]
    placement: int | None = None


class Options(NamedTuple):
    """What every job of one evaluation shares."""

    seed: int
    camera_size: int
    placements: tuple[Placement, ...] = ()
    video_dir: Path | None = None


@dataclass
class _Worker:
    """What a worker process loads once (``_init_worker``) and each of its jobs uses."""

    policy: Diffusion3DPolicy
    env_factory: EnvFactory
    trials_done: Any  # a multiprocessing queue: one item per finished trial


_worker: list[_Worker] = []  # one, in a worker process


def _sim_env() -> EnvFactory:
    from umigen.sim import SimEnv

    return SimEnv


def trial_seed(seed: int, task: str, robot: str, trial: int) -> int:
    """The policy-noise seed of one trial, independent of scheduling."""
    words = [seed, trial, zlib.crc32(task.encode()), zlib.crc32(robot.encode())]
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def run_job(
    policy: Diffusion3DPolicy,
    env_factory: EnvFactory,
    job: Job,
    options: Options,
    on_trial: Callable[[], None] = lambda: None,
) -> list[tuple[bool, int]]:
    """The trials of one job on one freshly made environment: (success, steps) per trial."""
    seed, camera = options.seed, policy.config.points.camera
    views = (camera,) if options.video_dir is None else tuple(dict.fromkeys((camera, "front")))
    env: Any = env_factory(
        job.task,
        job.robot,
        points=observed_points(policy.config),
        camera_size=options.camera_size,
        seed=seed,
        views=views,  # render only the camera the policy reads (and the front one, for a video)
    )
    if job.placement is not None:
        from umigen.sim.placement import PlacedEnv

        env = PlacedEnv(env, options.placements[job.placement])
    window = ObservationWindow(policy.config, make_processor(policy.config))
    generator = torch.Generator()
    act = actor(policy, generator)
    results = []
    try:
        for trial in job.trials:
            generator.manual_seed(trial_seed(seed, job.task, job.robot, trial))
            if options.video_dir is None:
                results.append(rollout(env, act, window, seed + trial))
            else:
                filmed = Filmed(env, camera)
                results.append(rollout(filmed, act, window, seed + trial))
                filmed.write(options.video_dir / video_name(job, trial, results[-1][0]))
            on_trial()
    finally:
        env.close()
    return results


class Filmed:
    """``env`` keeping, after its reset and every step, the front view beside the policy's camera."""

    def __init__(self, env: Any, camera: str) -> None:
        self.env, self.camera, self.horizon = env, camera, env.horizon
        self.frames: list[np.ndarray] = []

    def _keep(self) -> None:
        views = self.env.frames
        self.frames.append(np.concatenate([views[v].rgb for v in dict.fromkeys(("front", self.camera))], 1))

    def reset(self, seed: int) -> Any:
        obs = self.env.reset(seed)
        self.frames = []
        self._keep()
        return obs

    def step(self, action: np.ndarray) -> tuple[Any, bool]:
        out = self.env.step(action)
        self._keep()
        return out

    def write(self, path: Path) -> Path:
        from PIL import Image

        from umigen.viz.video import write_video

        path.parent.mkdir(parents=True, exist_ok=True)
        return write_video(path, [Image.fromarray(f) for f in self.frames], VIDEO_FPS)


def video_name(job: Job, trial: int, success: bool) -> str:
    at = "" if job.placement is None else f"-p{job.placement}"
    return f"{job.task}-{job.robot}{at}-trial{trial:03d}-{'success' if success else 'failure'}.mp4"


def _init_worker(
    checkpoint: str, env_factory: EnvFactory | None, inference_steps: int | None, trials_done: Any
) -> None:
    torch.set_num_threads(1)
    _worker[:] = [_Worker(load_policy(checkpoint, inference_steps), env_factory or _sim_env(), trials_done)]


def _worker_job(job: Job, options: Options) -> list[tuple[bool, int]]:
    (worker,) = _worker
    done = worker.trials_done
    return run_job(worker.policy, worker.env_factory, job, options, lambda: done.put(1))


def plan_jobs(
    tasks: Sequence[str], robots: Sequence[str], trials: int, workers: int, placements: int = 0
) -> list[Job]:
    """Every (task, robot[, placement]) split into ``ceil(workers / groups)`` contiguous trial chunks
    (at most one chunk per trial)."""
    at: list[int | None] = list(range(placements)) if placements else [None]
    groups = [(t, r, p) for t in tasks for r in robots for p in at]
    chunks = min(trials, max(1, math.ceil(workers / len(groups))))
    return [
        Job(task, robot, part.tolist(), placement)
        for task, robot, placement in groups
        for part in np.array_split(np.arange(trials), chunks)
    ]


def _run_jobs(
    directory: Path,
    jobs: list[Job],
    workers: int,
    options: Options,
    setup: tuple[EnvFactory | None, int | None],
    on_trial: OnTrial,
) -> list[list[tuple[bool, int]]]:
    """Every job's (success, steps) per trial, in this process (``workers == 1``) or spawned ones."""
    env_factory, inference_steps = setup
    total, done = sum(len(j.trials) for j in jobs), 0

    def one_more() -> None:
        nonlocal done
        done += 1
        on_trial(done, total)

    if workers == 1:
        policy = load_policy(directory, inference_steps)
        factory = env_factory or _sim_env()
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return [run_job(policy, factory, job, options, one_more) for job in jobs]
        finally:
            torch.set_num_threads(threads)
    context = get_context("spawn")
    trials_done = context.Queue()
    with ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=context,
        initializer=_init_worker,
        initargs=(str(directory), env_factory, inference_steps, trials_done),
    ) as pool:
        futures = [pool.submit(_worker_job, job, options) for job in jobs]
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            while not trials_done.empty():
                trials_done.get()
                one_more()
        outcomes = [f.result() for f in futures]
        while done < total:  # the last reports may still be on their way from the workers
            trials_done.get(timeout=30)
            one_more()
        return outcomes


def _cell(
    job_of: tuple[str, str, int | None],
    trials: int,
    jobs: list[Job],
    outcomes: list[list[tuple[bool, int]]],
    placements: Sequence[Placement],
) -> EvalCell:
    task, robot, at = job_of
    results = [
        res
        for job, out in zip(jobs, outcomes, strict=True)
        if (job.task, job.robot, job.placement) == job_of
        for res in out
    ]
    return EvalCell(
        task=task,
        robot=robot,
        successes=sum(ok for ok, _ in results),
        trials=trials,
        steps=[n for _, n in results],
        placement=None if at is None else placements[at],
    )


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
    placements: Sequence[Placement] = (),
    on_trial: OnTrial = lambda done, total: None,
    video_dir: Path | None = None,
) -> EvalReport:
    """Success counts of ``checkpoint`` over ``trials`` seeded trials per task × robot (× placement).

    ``workers``: processes (default: one per CPU core; ``1`` runs in this process). Rollouts use one
    torch thread (batch-1 inference is latency-bound: more threads only wait on each other).
    ``env_factory`` defaults to ``umigen.sim.SimEnv``; it must be importable by name for ``workers > 1``.
    With ``out_dir`` the report is also written as ``eval_report.json`` and ``eval_report.md``.
    ``num_inference_steps`` overrides the checkpoint's number of DDIM steps. ``placements``,
    ``on_trial``, ``video_dir``: the module docstring.
    """
    tasks = [task] if isinstance(task, str) else list(task)
    if trials < 1 or not tasks or not robots:
        raise ValueError("evaluate needs at least one task, one robot and one trial")
    directory = resolve_checkpoint(checkpoint)
    workers = workers or os.cpu_count() or 1
    jobs = plan_jobs(tasks, robots, trials, workers, len(placements))
    options = Options(seed, camera_size, tuple(placements), video_dir)
    start = time.perf_counter()
    outcomes = _run_jobs(directory, jobs, workers, options, (env_factory, num_inference_steps), on_trial)
    at: list[int | None] = list(range(len(placements))) if placements else [None]
    report = EvalReport(
        checkpoint=str(directory),
        policy=read_policy_file(directory / CONFIG_FILE).policy.type,
        seed=seed,
        trials=trials,
        tasks=tasks,
        robots=list(robots),
        placements=list(placements),
        cells=[
            _cell((t, r, p), trials, jobs, outcomes, placements) for t in tasks for r in robots for p in at
        ],
        wall_s=time.perf_counter() - start,
    )
    if out_dir is not None:
        write_report(report, out_dir)
    return report
