"""How many training steps the spatial experiment's policies need: evaluate the checkpoints a run of
``umigen experiment spatial`` saved along the way (e.g. 1000, 1500, 2000 of a 2000-step run) at the
config's evaluated points, a few trials each, and write ``docs/results/spatial_steps_<task>.{md,json}``.

The checkpoints of one run share its learning-rate schedule (cosine over the run's steps), so an
earlier checkpoint is that run stopped early, not a shorter run.

    .venv/bin/python bench/spatial_steps.py --task Lift --work-dir runs/spatial \
        --steps 1000 1500 2000 --trials 5 --workers 2
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from schemas.spatial import POLICIES
from tasks.spatial import commit, point_placements, read_config
from tasks.tables import machine_description
from umigen.io.atomic import write_atomic
from umigen.policy import evaluate

CONFIGS = Path("experiments/spatial")


def run_dir(work_dir: Path, task: str, policy: str, run_steps: int) -> Path:
    """The one training folder of ``policy`` in the experiment's work dir (its name carries the
    dataset fingerprint, the steps and the batch size)."""
    found = sorted((work_dir / task / "train").glob(f"{policy}-*-s{run_steps}-b*"))
    if len(found) != 1:
        raise SystemExit(
            f"{work_dir / task / 'train'}: expected one {policy} run of {run_steps} steps, found {found}"
        )
    return found[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="Lift")
    ap.add_argument("--work-dir", type=Path, default=Path("runs/spatial"))
    ap.add_argument("--steps", type=int, nargs="+", default=[1000, 1500, 2000])
    ap.add_argument("--policies", nargs="+", default=list(POLICIES[:2]), choices=POLICIES)
    ap.add_argument("--trials", type=int, default=5, help="trials per evaluated point")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("docs/results"))
    args = ap.parse_args()

    config = read_config(CONFIGS / f"{args.task}.yaml", args.task)
    placements = point_placements(config)
    run_steps = config.train.steps
    rows: list[dict[str, object]] = []
    began = time.perf_counter()
    for policy in args.policies:
        folder = run_dir(args.work_dir, args.task, policy, run_steps)
        for step in args.steps:
            checkpoint = folder / "checkpoints" / f"{step:06d}"
            report = evaluate(
                checkpoint, args.task, ["Panda"], args.trials, config.seed, workers=args.workers,
                placements=placements,
            )  # fmt: skip
            ok = sum(c.successes for c in report.cells)
            n = sum(c.trials for c in report.cells)
            rows.append({"policy": policy, "step": step, "successes": ok, "trials": n})
            print(f"{policy} step {step}: {ok}/{n}", flush=True)
    minutes = (time.perf_counter() - began) / 60
    meta = {
        "task": args.task,
        "run_steps": run_steps,
        "points": [list(p.xy) for p in placements],
        "trials_per_point": args.trials,
        "commit": commit(),
        "machine": machine_description("cpu"),
        "minutes": round(minutes, 1),
    }
    write_atomic(
        args.out / f"spatial_steps_{args.task}.json", json.dumps({**meta, "rows": rows}, indent=2) + "\n"
    )
    lines = [
        f"# {args.task}: success at the evaluated points against training steps",
        "",
        f"Produced by `bench/spatial_steps.py --task {args.task} --steps {' '.join(map(str, args.steps))} "
        f"--trials {args.trials}` at commit {meta['commit']} on {meta['machine']}, {minutes:.1f} min: "
        f"checkpoints of the {run_steps}-step runs of `umigen experiment spatial` (one cosine schedule "
        f"over {run_steps} steps), {args.trials} trials at each of the {len(placements)} evaluated points "
        f"(within ±{config.evaluation.radius_m} m), Panda.",
        "",
        "| policy | " + " | ".join(f"step {s}" for s in args.steps) + " |",
        "|---|" + "---|" * len(args.steps),
    ]
    for policy in args.policies:
        cells = [r for r in rows if r["policy"] == policy]
        lines.append(f"| {policy} | " + " | ".join(f"{r['successes']}/{r['trials']}" for r in cells) + " |")
    write_atomic(args.out / f"spatial_steps_{args.task}.md", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
