"""End-to-end latency of ``umigen generate`` on DemoGen's flower job (3 sources × 16 placements = 48
demos), from a fresh process each time, against DemoGen's own ≈ 4 s to generate and write them.

Scenarios, each from a new interpreter with a fresh output dataset and results folder (nothing cached):

- ``direct``: the same generation and write in plain Python (no Prefect): the floor;
- ``no server``: ``umigen generate`` with no PREFECT_API_URL (it starts Prefect's temporary API server
  at once, overlapping its own imports; goal: within 2 × DemoGen);
- ``prefect default``: the generate flow called from Python with Prefect's own lazy temporary server,
  for comparison;
- ``with server``: ``umigen generate`` with PREFECT_API_URL pointing at ``prefect server start`` run by
  this script on 127.0.0.1 and a free port (goal: faster than DemoGen);
- ``cached``: the same command again on the same results folder (every task Cached), with the server.

Run: ``.venv/bin/python bench/cli_latency.py [--repeats 3]``; prints the median wall time of each, and
its ratio to DemoGen's figure. Prefect's state lives in a temporary PREFECT_HOME (warmed first).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flows.runtime import prefect_server
from tasks.specs import write_spec

DEMOGEN_S = 4.0  # DemoGen generating + writing flower's 48 demos on this machine (bench/generate.py)
DIRECT = """
import sys
from storage import materialise
from umigen.generation import load_job
job = load_job(sys.argv[1])
materialise(sys.argv[2], [e for i in range(len(job.sources)) for e in job.generate(i)], tag="direct")
"""
PREFECT_DEFAULT = """
import sys
from pathlib import Path
from flows.generate import generate
from flows.models import GenerateParams
generate(GenerateParams(specs=[Path(sys.argv[1])], out=sys.argv[2], results=Path(sys.argv[3])))
"""


def flower_spec(path: Path) -> Path:
    from tests.generation.demogen_reference import demogen_spec

    return write_spec(demogen_spec("flower", "linear"), path)


def timed(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        spec = flower_spec(tmp / "flower.yaml")
        base = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
        base |= {"PREFECT_HOME": str(tmp / "prefect-home"), "PYTHONPATH": str(ROOT)}
        umigen = [sys.executable, "-m", "flows.cli", "generate", str(spec)]
        runs = iter(range(10_000))

        def fresh() -> tuple[str, str]:
            n = next(runs)
            return str(tmp / f"ds{n}"), str(tmp / f"results{n}")

        out, res = fresh()
        timed([*umigen, "--out", out, "--results", res], base)  # warm-up: creates the DB
        scenarios: dict[str, list[float]] = {k: [] for k in ("direct", "no server", "prefect default")}
        for _ in range(args.repeats):
            out, _ = fresh()
            scenarios["direct"].append(timed([sys.executable, "-c", DIRECT, str(spec), out], base))
            out, res = fresh()
            scenarios["no server"].append(timed([*umigen, "--out", out, "--results", res], base))
            out, res = fresh()
            quiet = base | {"PREFECT_LOGGING_LEVEL": "WARNING"}
            scenarios["prefect default"].append(
                timed([sys.executable, "-c", PREFECT_DEFAULT, str(spec), out, res], quiet)
            )
        server = prefect_server(base)
        server.wait()
        try:
            served = base | {"PREFECT_API_URL": server.url}
            out, res = fresh()
            timed([*umigen, "--out", out, "--results", res], served)  # warm the server
            scenarios["with server"], scenarios["cached"] = [], []
            for _ in range(args.repeats):
                out, res = fresh()
                scenarios["with server"].append(timed([*umigen, "--out", out, "--results", res], served))
                scenarios["cached"].append(timed([*umigen, "--out", out, "--results", res], served))
        finally:
            server.stop()
    print(
        f"umigen generate, DemoGen flower (48 demos); DemoGen itself: {DEMOGEN_S:.1f} s; median of {args.repeats}"
    )
    for name, walls in scenarios.items():
        med = statistics.median(walls)
        runs_s = ", ".join(f"{w:.1f}" for w in walls)
        print(f"{name:16s} {med:5.1f} s  ({med / DEMOGEN_S:4.2f} × DemoGen)   runs: {runs_s}")


if __name__ == "__main__":
    main()
