"""Success against training steps: how few steps a cpu-preset policy needs before its success holds.

    python bench/train_steps.py --task Lift --run runs/tables/Lift/W-DP3-n50-s2500-b64 \
        [--at 500,1000,1500,2000,2500] [--trials 20]           # a run's checkpoints, e.g. a table cell's
    python bench/train_steps.py --task PickPlaceCan --dataset runs/tables/PickPlaceCan@sim-... \
        [--config W-DP3] [--steps 5000] [--at 1000,...]        # train one first (cpu preset, batch 64)

Re-executes itself with glibc's malloc tuned. Evaluates each checkpoint in ``--at`` of the run on the
Panda with the same ``--trials`` seeded trials; with ``--dataset`` it trains the run first (a Table 1
configuration; checkpoints at each of ``--at``; resumable). A checkpoint already evaluated
(``<run>/step_evals/<step>/eval_report.json``) is not evaluated again. Prints, and writes to
``<out>/train_steps_<task>_<run>.json``, per checkpoint: its steps, successes, and the training minutes
that reached it.

An intermediate checkpoint of a run has not had its learning rate annealed to zero as a run of that
many steps would (cosine decay over the whole run): it is a lower bound on what that shorter run
reaches.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from schemas.policy import TrainConfig
from tasks.tables import CONFIGS, TRAINED_ON
from umigen.policy import evaluate, make_config, reexec_with_malloc_tuning, train
from umigen.policy.checkpoint import training_wall_s
from umigen.policy.constants import CHECKPOINTS_DIR
from umigen.policy.report import REPORT_JSON, read_report

STEP_EVALS = "step_evals"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--run", type=Path, help="the training's folder (default: under --work-dir)")
    parser.add_argument("--dataset", help="URI@tag of the task's expert demos: train the run first")
    parser.add_argument("--config", default="W-DP3", choices=list(CONFIGS))
    parser.add_argument("--steps", type=int, default=8000)
    parser.add_argument("--at", default="1000,2000,4000,8000", help="checkpoints to evaluate")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--work-dir", type=Path, default=ROOT / "runs" / "steps")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results")
    args = parser.parse_args()
    reexec_with_malloc_tuning()

    at = sorted(int(s) for s in args.at.split(","))
    run = args.run or args.work_dir / f"{args.task}-{args.config}-s{args.steps}-b{args.batch_size}"
    if args.dataset:
        policy, camera, frame = CONFIGS[args.config]
        config = TrainConfig(
            dataset=args.dataset,
            out_dir=run,
            policy=make_config(policy, "cpu", camera=camera, frame=frame),
            steps=args.steps,
            batch_size=args.batch_size,
            checkpoint_every=math.gcd(*at),
            log_every=100,
            num_threads=args.threads,
            progress=sys.stderr.isatty(),
        )
        train(config)
    rows = []
    for steps in at:
        checkpoint = run / CHECKPOINTS_DIR / f"{steps:06d}"
        evaluated = run / STEP_EVALS / checkpoint.name  # beside, not in, the checkpoint (its cache key)
        if (evaluated / REPORT_JSON).is_file():
            report = read_report(evaluated / REPORT_JSON)
        else:
            report = evaluate(
                checkpoint, args.task, [TRAINED_ON], args.trials, 0, workers=args.workers, out_dir=evaluated
            )
        cell = report.cell(args.task, TRAINED_ON)
        rows.append(
            {
                "steps": steps,
                "successes": cell.successes,
                "trials": cell.trials,
                "train_minutes": training_wall_s(checkpoint) / 60,
            }
        )
        print(
            f"{args.task} {run.name} {steps:6d} steps: {cell.successes}/{cell.trials} "
            f"({rows[-1]['train_minutes']:.1f} min of training)",
            flush=True,
        )
    result = {"task": args.task, "run": str(run), "trials": args.trials, "checkpoints": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"train_steps_{args.task}_{run.name}.json"
    path.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
