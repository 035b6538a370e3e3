"""Fan-out cost of the ``generate`` flow on the Kiwi protocol: 3 source demos × 8 placements × 9
perturbations = 216 generated episodes, from the bundled example's handheld sessions (wrist camera,
rest static, VAO on), thread runner vs a local Dask cluster.

For each runner, the same branches (one per source × placement, 9 episodes each) run twice: through
the flow (Prefect tasks with content-hash cache keys and persisted results; a fresh results folder so
nothing is cached) and as plain Python: the same task bodies (``task.fn``) on the same executor (a
thread pool / the same kind of local Dask cluster) with the same final materialisation. Prefect's overhead is the difference, printed as a share
of the flow's wall time, per task, and against the goal of 10 % of the generation work. The API server
is up before timing (its start-up is ``bench/cli_latency.py``'s subject).

Run: ``.venv/bin/python bench/fanout.py [--work runs/bench] [--workers 2] [--repeats 3]``; the sessions
(about a minute to make at 640 × 480) and the ingested ``recorded`` dataset are kept in ``--work``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from flows.runtime import configure_prefect, start_temporary_server

configure_prefect(verbose=False)
SERVER = start_temporary_server()

from flows.generate import generate
from flows.models import GenerateParams
from flows.runtime import task_runner
from storage import materialise
from tasks.example import example_spec
from tasks.generate import annotate, generate_branch, inputs_fingerprint, load_job
from tasks.specs import write_spec
from umigen.calibration import calibrate_session
from umigen.example import make_example_sessions
from umigen.io.session_folder import read_session


def prepare(work: Path, demos: int) -> list[Path]:
    """The example sessions, their ingested episodes (``work/recorded``) and one spec per demo."""
    sessions = sorted((work / "sessions").glob("demo_*"))[:demos]
    if len(sessions) < demos:
        print(f"making {demos} example sessions in {work / 'sessions'} …", flush=True)
        sessions = make_example_sessions(work / "sessions", n_demos=demos)
    recorded = work / "recorded"
    if not recorded.exists():
        print("ingesting …", flush=True)
        materialise(str(recorded), [calibrate_session(read_session(s)) for s in sessions])
    specs = []
    for s in sessions:
        eid = read_session(s).manifest.session_id
        specs.append(write_spec(example_spec(s, str(recorded), eid), work / "specs" / f"{s.name}.yaml"))
    return specs


def plain(specs: list[Path], out: Path, runner: str, workers: int) -> float:
    """The flow's work without Prefect: the same task bodies (``.fn``) on the same kind of executor."""
    t0 = time.perf_counter()
    branches = [b for s in specs for b in annotate.fn(s, inputs_fingerprint(s)).branches(8)]
    if runner == "thread":
        with ThreadPoolExecutor(workers) as pool:
            results = list(pool.map(generate_branch.fn, branches))
    else:
        from dask.distributed import Client, LocalCluster

        with (
            LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            ) as c,
            Client(c) as client,
        ):
            results = client.gather(client.map(generate_branch.fn, branches, pure=False))
    materialise(str(out), [e for r in results for e in r], tag="plain")
    return time.perf_counter() - t0


def flow(specs: list[Path], out: Path, runner: str, workers: int, results: Path) -> tuple[float, int]:
    params = GenerateParams(specs=specs, out=str(out), results=results)
    f = generate.with_options(task_runner=task_runner(runner, workers=workers))
    t0 = time.perf_counter()
    r = f(params)
    assert r.cached_branches == 0 and r.written == r.episodes, r
    return time.perf_counter() - t0, r.branches


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, default=Path("runs/bench"))
    ap.add_argument("--demos", type=int, default=3)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runners", default="thread,dask")
    args = ap.parse_args()
    specs = prepare(args.work.resolve(), args.demos)
    if SERVER is not None:
        SERVER.wait()
    n_episodes = sum(load_job(s).num_episodes for s in specs)
    print(
        f"Kiwi protocol: {len(specs)} demos → {n_episodes} episodes; {args.workers} workers; {os.cpu_count()} CPUs"
    )
    for runner in args.runners.split(","):
        t_plain, t_flow, tasks = [], [], 0
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory(dir=args.work) as tmp:
                t_plain.append(plain(specs, Path(tmp) / "plain", runner, args.workers))
                shutil.rmtree(Path(tmp) / "plain")
                seconds, tasks = flow(specs, Path(tmp) / "flow", runner, args.workers, Path(tmp) / "results")
                t_flow.append(seconds)
        p, f = statistics.median(t_plain), statistics.median(t_flow)
        tasks += len(specs) + 1  # annotate per spec, one materialise
        print(
            f"{runner:6s}: plain {p:6.1f} s, flow {f:6.1f} s; Prefect overhead {f - p:+5.1f} s = "
            f"{100 * (f - p) / f:4.1f} % of the flow ({1000 * (f - p) / tasks:.0f} ms per task, {tasks} tasks); "
            f"{100 * (f - p) / p:4.1f} % of the work (goal < 10 %)"
        )
        runs = ", ".join(f"{a:.1f} / {b:.1f}" for a, b in zip(t_plain, t_flow, strict=True))
        print(f"        runs, plain / flow (s): {runs}")


if __name__ == "__main__":
    main()
