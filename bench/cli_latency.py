"""``umigen generate`` on DemoGen's flower job (3 sources × 16 placements = 48 demos, DemoGen's stepwise
replanning) from a fresh shell, beside DemoGen's own ``gen_demo.py`` from a fresh shell, in one run.

Every command runs in a new process with a fresh output dataset and results folder (nothing cached but
what the scenario names). Two phases, each interleaving its scenarios round by round with DemoGen's
command (``bench/demogen.py``), so each ratio compares runs made side by side:

1. no server running: ``gen_demo.py``; ``direct``, the same generation and write in plain Python (no
   Prefect, the floor); ``no server``, ``umigen generate`` without PREFECT_API_URL (it starts Prefect's
   temporary API server itself; goal: no slower than ``gen_demo.py``);
2. ``prefect server start`` running (started by this script on 127.0.0.1 and a free port, warmed):
   ``gen_demo.py``; ``with server``, ``umigen generate`` with PREFECT_API_URL pointing at it (goal: at
   most half ``gen_demo.py``'s time); ``cached``, the same command again on the same results folder
   (every task Cached).

Run: ``.venv/bin/python bench/cli_latency.py [--rounds 3] [--record]``; prints each scenario's runs and
median, and DemoGen's median over it. Prefect's state lives in a temporary PREFECT_HOME (warmed first).
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench import demogen
from bench.record import Figure, interleaved, machine, record
from flows.runtime import prefect_server
from tasks.specs import write_spec

DIRECT = """
import sys
from storage import materialise
from umigen.generation import load_job
job = load_job(sys.argv[1])
materialise(sys.argv[2], [e for i in range(len(job.sources)) for e in job.generate(i)], tag="direct")
"""
UMIGEN = Path(sys.executable).with_name("umigen")
"""The ``umigen`` command as installed beside this interpreter."""


def flower_spec(path: Path) -> Path:
    from tests.generation.demogen_reference import demogen_spec

    return write_spec(demogen_spec("flower", "stepwise"), path)


def timed(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")
    return wall


def report(phase: str, times: dict[str, list[float]]) -> None:
    print(phase)
    for name, walls in times.items():
        runs = ", ".join(f"{w:.2f}" for w in walls)
        print(f"  {name:12s} {statistics.median(walls):6.2f} s   runs: {runs}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--record", action="store_true", help="append the figures to docs/results/bench.md")
    args = ap.parse_args()
    demogen.require()
    load = machine()
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        spec = flower_spec(tmp / "flower.yaml")
        base = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
        base |= {"PREFECT_HOME": str(tmp / "prefect-home"), "PYTHONPATH": str(ROOT)}
        runs = itertools.count()

        def umigen(env: dict[str, str], results: str | None = None) -> float:
            n = next(runs)
            res = results or str(tmp / f"results{n}")
            return timed(
                [str(UMIGEN), "generate", str(spec), "--out", str(tmp / f"ds{n}"), "--results", res], env
            )

        umigen(base)  # warm-up: creates Prefect's database
        first = interleaved(
            args.rounds,
            {
                "gen_demo.py": demogen.gen_demo_s,
                "direct": lambda: timed(
                    [sys.executable, "-c", DIRECT, str(spec), str(tmp / f"d{next(runs)}")], base
                ),
                "no server": lambda: umigen(base),
            },
        )
        server = prefect_server(base)
        server.wait()
        try:
            served = base | {"PREFECT_API_URL": server.url}
            umigen(served)  # warm the server

            def cached() -> float:
                res = str(tmp / "results-cached")
                if not Path(res).exists():
                    umigen(served, res)
                return umigen(served, res)

            second = interleaved(
                args.rounds,
                {"gen_demo.py": demogen.gen_demo_s, "with server": lambda: umigen(served), "cached": cached},
            )
        finally:
            server.stop()
    report(f"no server running, medians of {args.rounds} interleaved rounds (wall seconds)", first)
    report(f"prefect server running, medians of {args.rounds} interleaved rounds (wall seconds)", second)
    med1 = {k: statistics.median(v) for k, v in first.items()}
    med2 = {k: statistics.median(v) for k, v in second.items()}
    figures = [
        Figure("gen_demo.py vs direct (plain Python)", "s", med1["direct"], med1["gen_demo.py"]),
        Figure(
            "gen_demo.py vs umigen generate, no server",
            "s",
            med1["no server"],
            med1["gen_demo.py"],
            speedup_goal=1.0,
        ),
        Figure(
            "gen_demo.py vs umigen generate, with server",
            "s",
            med2["with server"],
            med2["gen_demo.py"],
            speedup_goal=2.0,
        ),
        Figure("gen_demo.py vs umigen generate, cached", "s", med2["cached"], med2["gen_demo.py"]),
    ]
    for f in figures:
        print(f.line())
    if args.record:
        record(
            "Command latency (bench/cli_latency.py)",
            f"bench/cli_latency.py --rounds {args.rounds}",
            "DemoGen's flower job (48 demos) from a fresh shell: DemoGen's own `gen_demo.py` beside `umigen "
            "generate` (wall time, fresh output and results each run), first with no Prefect server "
            "running, then with `prefect server start` running; DemoGen's figure is its median in the "
            "same phase.",
            figures,
            args.rounds,
            load,
        )


if __name__ == "__main__":
    main()
