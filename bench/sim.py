"""Simulation benchmark: rendering speed, scripted-expert success, and replay of generated episodes.

    python bench/sim.py speed  [--steps 150]            steps/s, wrist + front camera at 84x84, one core
    python bench/sim.py expert [--episodes 20]          expert success per task x arm
    python bench/sim.py replay [--episodes 2]           replay check on expert episodes (self-replay)
    common: --tasks Lift Stack ... --robots Panda ... --workers 2

Each task x arm runs in its own spawned process (one rendering environment per process); ``speed`` pins
each process to one core and the CPU renderer to one thread. ``replay_report(episodes, sources)`` is the
entry point for generated datasets: it replays them and prints success and observation fidelity split by
VAO on / off (``Episode.meta.lineage.vao``); the ``replay`` mode feeds it expert episodes replayed as
they are, until the generator's output is wired in.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from schemas.episode import Episode
from umigen.sim import ROBOTS, TASKS, SimEnv, collect_expert_episodes, expert_successes
from umigen.sim.collect import episode_seed
from umigen.sim.experts import make_expert
from umigen.sim.parallel import run_jobs
from umigen.sim.replay import ReplayResult, replay_parallel

SPEED_GOAL_SPS = 25.0
SUCCESS_GOAL = 0.95


def steps_per_second(task: str, robot: str, steps: int, core: int) -> float:
    """Control steps per second of a ``SimEnv`` with both cameras at 84x84, driven by the expert, on one
    core (``core``); resets are not timed."""
    os.sched_setaffinity(0, {core % os.cpu_count()})
    with SimEnv(task, robot) as env:
        done, elapsed, seed = 0, 0.0, 0
        while done < steps:
            env.reset(seed=episode_seed(0, seed))
            expert = make_expert(task, robot)
            start = time.perf_counter()
            for _ in range(min(env.horizon, steps - done)):
                env.step(expert.act(env.privileged()))
                done += 1
                if expert.done:
                    break
            elapsed += time.perf_counter() - start
            seed += 1
    return done / elapsed


def _table(title: str, rows: dict[tuple[str, str], str], tasks: Sequence[str], robots: Sequence[str]) -> None:
    print(f"\n{title}")
    width = max(len(t) for t in tasks) + 2
    print("".ljust(width) + "".join(r.rjust(15) for r in robots))
    for task in tasks:
        print(task.ljust(width) + "".join(rows.get((task, r), "-").rjust(15) for r in robots))


def bench_speed(tasks: Sequence[str], robots: Sequence[str], steps: int, workers: int) -> None:
    os.environ["LP_NUM_THREADS"] = "1"  # llvmpipe: render on the pinned core only
    pairs = [(t, r) for t in tasks for r in robots]
    sps = run_jobs(steps_per_second, [(t, r, steps, i) for i, (t, r) in enumerate(pairs)], workers)
    _table(
        f"steps/s, wrist + front camera 84x84, {steps} steps, one core each (goal >= {SPEED_GOAL_SPS:g})",
        {p: f"{v:.1f}" for p, v in zip(pairs, sps, strict=True)},
        tasks,
        robots,
    )


def bench_expert(tasks: Sequence[str], robots: Sequence[str], episodes: int, workers: int) -> None:
    pairs = [(t, r) for t in tasks for r in robots]
    start = time.perf_counter()
    outcomes = run_jobs(expert_successes, [(t, r, episodes) for t, r in pairs], workers)
    rows = {p: f"{np.mean(o):.0%} ({sum(o)}/{len(o)})" for p, o in zip(pairs, outcomes, strict=True)}
    _table(f"expert success, {episodes} episodes each (goal >= {SUCCESS_GOAL:.0%})", rows, tasks, robots)
    print(f"({time.perf_counter() - start:.0f} s)")


def replay_report(
    episodes: list[Episode], sources: dict[str, Episode] | None = None, workers: int = 2
) -> list[ReplayResult]:
    """Replay ``episodes`` (any tasks and arms) and print replay success and observation fidelity per
    task x arm, split by VAO on / off; ``sources`` maps source episode ids to source episodes."""
    results = replay_parallel(episodes, sources, workers=workers)
    groups: dict[tuple[str, str, bool], list[ReplayResult]] = {}
    for e, r in zip(episodes, results, strict=True):
        groups.setdefault((e.meta.task, e.meta.embodiment, e.meta.lineage.vao), []).append(r)
    print("\nreplay: success, mean NN distance generated<->rendered wrist cloud, share of points unseen")
    print(f"{'task':20}{'robot':10}{'vao':6}{'n':>5}{'success':>10}{'nn (mm)':>10}{'unseen':>9}")
    for (task, robot, vao), rs in sorted(groups.items()):
        success = np.mean([r.success for r in rs])
        nn = 1000 * np.nanmean(np.concatenate([r.nn_distance_m for r in rs]))
        unseen = np.nanmean(np.concatenate([r.unseen_share for r in rs]))
        on = "on" if vao else "off"
        print(f"{task:20}{robot:10}{on:6}{len(rs):5d}{success:10.0%}{nn:10.2f}{unseen:9.1%}")
    return results


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("mode", choices=["speed", "expert", "replay"])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    parser.add_argument("--episodes", type=int, default=None, help="per task x arm (expert: 20, replay: 2)")
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--workers", type=int, default=None, help="processes (speed: 1, others: 2)")
    args = parser.parse_args(argv)
    if args.mode == "speed":  # one at a time by default: timings from processes sharing cores mislead
        bench_speed(args.tasks, args.robots, args.steps, args.workers or 1)
    elif args.mode == "expert":
        bench_expert(args.tasks, args.robots, args.episodes or 20, args.workers or 2)
    else:
        workers = args.workers or 2
        pairs = [(t, r, args.episodes or 2) for t in args.tasks for r in args.robots]
        episodes = [e for batch in run_jobs(collect_expert_episodes, pairs, workers) for e in batch]
        replay_report(episodes, workers=workers)


if __name__ == "__main__":
    main()
