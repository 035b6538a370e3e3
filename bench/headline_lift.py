"""The headline result: W-DP3 trained on Panda Lift expert demos, evaluated unchanged on four arms.

    python bench/headline_lift.py [--work-dir runs/headline] [--demos 100] [--steps 8000]
        [--batch-size 64] [--threads 1] [--trials 30] [--robots Panda,UR5e,Kinova3,IIWA] [--workers 2]

Re-executes itself with glibc's malloc tuned (``umigen.policy.runtime``). Three stages, each reused
when ``--work-dir`` already holds its output, so an interrupted run picks up where it stopped:

1. **collect**: ``umigen sim collect --task Lift --robot Panda --episodes N`` (the command a user
   runs) into ``<work-dir>/lift_panda``, tagged ``expert-nN``;
2. **train**: W-DP3 (``cpu`` preset: wrist cloud, base frame, 512 points) with ``umigen.policy.train``;
   training resumes from its last checkpoint, and the wall time of every training leg is added up;
3. **evaluate**: ``umigen.policy.evaluate`` on every arm, ``--trials`` seeded trials each.

Writes ``docs/results/headline_wdp3_lift.{json,md}``: the success table beside the paper's counts
and the goals, the training time, and the configuration.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from schemas.policy import OptimizerConfig, TrainConfig
from storage import list_tags
from tasks.policy import final_checkpoint
from tasks.tables import PAPER_TABLE2
from umigen.policy import evaluate, make_config, reexec_with_malloc_tuning, train

TASK = "Lift"
PAPER = PAPER_TABLE2[TASK]  # W-DP3 successes of 30 (paper Table 2: Panda 30, UR5e 21, Kinova3 28, IIWA 30)
GOAL = PAPER  # the goal: every arm at or above the paper's count
RESULTS = ROOT / "docs" / "results"
TIMING_FILE = "training_wall_s.json"


def collect(dataset: Path, demos: int) -> str:
    tag = f"expert-n{demos}"
    if dataset.exists() and tag in list_tags(str(dataset)):
        return f"{dataset}@{tag}"
    cmd = [sys.executable, "-m", "flows.cli", "sim", "collect", "--task", TASK, "--robot", "Panda"]
    cmd += ["--episodes", str(demos), "--out", str(dataset), "--tag", tag]
    subprocess.run(cmd, cwd=ROOT, check=True)
    return f"{dataset}@{tag}"


def train_timed(config: TrainConfig) -> tuple[Path, float]:
    """Train (resuming) and return the final checkpoint and the summed wall time of all legs."""
    timing = config.out_dir / TIMING_FILE
    legs = json.loads(timing.read_text()) if timing.exists() else []
    finished = final_checkpoint(config).is_dir()
    start = time.perf_counter()
    checkpoint = train(config)
    if not finished:
        legs.append(time.perf_counter() - start)
        timing.write_text(json.dumps(legs))
    return checkpoint, sum(legs)


def _shown(path: str) -> str:
    """``path`` relative to the checkout when inside it (the report is committed)."""
    return path.removeprefix(f"{ROOT}/")


def markdown(report: dict) -> str:
    cells = {c["robot"]: c["successes"] for c in report["eval"]["cells"]}
    trials = report["eval"]["trials"]
    rows = [
        "| | " + " | ".join(report["eval"]["robots"]) + " |",
        "|---|" + "---|" * len(report["eval"]["robots"]),
        "| UMIGen W-DP3 | " + " | ".join(f"{cells[r]}/{trials}" for r in report["eval"]["robots"]) + " |",
        "| paper W-DP3 | " + " | ".join(f"{PAPER[r]}/30" for r in report["eval"]["robots"]) + " |",
        "| goal | " + " | ".join(f"≥ {GOAL[r]}/30" for r in report["eval"]["robots"]) + " |",
    ]
    t = report["training"]
    return "\n".join(
        [
            "# W-DP3 on Lift: trained on Panda, deployed on four arms",
            "",
            f"Produced by `bench/headline_lift.py` on {report['machine']}.",
            "",
            *rows,
            "",
            f"- Demonstrations: {report['demos']} scripted-expert Panda Lift episodes ({report['dataset']}).",
            f"- Policy: DP3 `{t['preset']}` preset (down_dims {t['down_dims']}, {t['num_points']} points, "
            f"wrist camera, base frame), {t['steps']} steps at batch {t['batch_size']}, lr {t['lr']}, "
            f"{t['threads']} torch thread(s).",
            f"- Training time: {t['wall_s'] / 60:.1f} min ({t['wall_s'] / t['steps']:.2f} s per step).",
            f"- Evaluation: {trials} seeded trials per arm, {report['eval']['wall_s'] / 60:.1f} min; "
            f"steps per trial in `headline_wdp3_lift.json`.",
            f"- Goal met: {'yes' if report['goal_met'] else 'NO'}.",
            "",
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work-dir", type=Path, default=ROOT / "runs" / "headline")
    parser.add_argument("--demos", type=int, default=100)
    parser.add_argument("--steps", type=int, default=8000)
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--robots", default=",".join(PAPER))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--machine", default="a 2-core CPU machine (no GPU)")
    args = parser.parse_args()
    reexec_with_malloc_tuning()

    dataset = collect(args.work_dir.resolve() / "lift_panda", args.demos)
    policy = make_config("dp3", "cpu", camera="wrist", frame="base")
    config = TrainConfig(
        dataset=dataset,
        out_dir=args.work_dir / f"wdp3_s{args.steps}_b{args.batch_size}",
        policy=policy,
        steps=args.steps,
        batch_size=args.batch_size,
        optimizer=OptimizerConfig(lr=args.lr),
        checkpoint_every=1000,
        log_every=100,
        num_threads=args.threads,
        device=args.device,
        progress=sys.stderr.isatty(),
    )
    checkpoint, wall_s = train_timed(config)
    robots = args.robots.split(",")
    result = evaluate(checkpoint, TASK, robots, trials=args.trials, seed=0, workers=args.workers)
    met = all(result.cell(TASK, r).successes * 30 >= GOAL[r] * result.trials for r in robots)
    report = {
        "machine": args.machine,
        "dataset": _shown(dataset),
        "demos": args.demos,
        "checkpoint": str(checkpoint.relative_to(args.work_dir)),
        "training": {
            "preset": "cpu",
            "down_dims": list(policy.down_dims),
            "num_points": policy.shape_meta.num_points,
            "steps": args.steps,
            "batch_size": args.batch_size,
            "lr": args.lr,
            "threads": args.threads,
            "device": args.device,
            "wall_s": wall_s,
        },
        "eval": result.model_dump(mode="json", exclude={"checkpoint"}),
        "paper": PAPER,
        "goal": GOAL,
        "goal_met": met,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "headline_wdp3_lift.json").write_text(json.dumps(report, indent=2) + "\n")
    (RESULTS / "headline_wdp3_lift.md").write_text(markdown(report))
    print(markdown(report))


if __name__ == "__main__":
    main()
