"""Generated wrist demonstrations in simulation: replay success and observation fidelity per VAO variant,
against the floor of the recorded demonstrations replayed in the same run.

For each task × arm: scripted-expert sources (wrist camera) are collected; new demos are generated from
them with the manipulated object moved (``rest: static``, absolute actions; specs from
``umigen.sim.generation_specs``), once per VAO variant (off; on, the paper's crop; on + z-buffer; on +
z-buffer + fused fill); every generated episode's actions are replayed with the object placed as its
placement says, and its wrist cloud is compared at every frame with what the simulator renders there:
``nn`` the symmetric mean nearest-neighbour distance (mm), ``unseen`` the share of generated points the
camera could not see. The *floor* is the same comparison for the sources themselves, replayed as
recorded: the replay renders the very view the source recorded and samples it the same way, so it is
nearly zero. ``resampled`` is the floor of any cloud made from other views (as a generated one is): the
distance between the rendered cloud and another farthest-point sample of the same rendered view.
Goals (generation correctness issue), best variant: unseen ≤ 3 % and nn ≤ 1.5 × the floor; the table
prints the ratio to both floors.

Run: ``MUJOCO_GL=egl .venv/bin/python bench/sim_generated.py [--tasks Lift PickPlaceCan]
[--robots Panda UR5e Kinova3 IIWA] [--sources 2] [--placements 4] [--workers 2] [--record]``;
``--record`` writes each task × arm's rows to ``docs/results/sim_generated.json`` as soon as they are
measured (a re-run with ``--record`` skips the pairs recorded at the same settings, so an interrupted
run goes on where it stopped) and renders ``docs/results/sim_generated.md`` from it.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.record import commit, write_atomic
from tasks.sim import generate_from
from umigen.sim import ROBOTS, collect_expert_episodes
from umigen.sim.generation_specs import VAO_VARIANTS, random_placements, vao_variant
from umigen.sim.parallel import run_jobs
from umigen.sim.replay import ReplayResult, replay_parallel
from umigen.sim.spec import generated_tasks

UNSEEN_GOAL = 0.03
NN_GOAL_RATIO = 1.5
POINTS = 512
RECORD = ROOT / "docs" / "results" / "sim_generated.md"
RECORD_JSON = RECORD.with_suffix(".json")


def collect(task: str, robot: str, sources: int) -> list:
    return collect_expert_episodes(task, robot, sources, seed=0, points=POINTS)


def fidelity(results: list[ReplayResult]) -> tuple[float, float, float, float]:
    """(success share, mean nn in mm, mean unseen share, mean resampling floor in mm) over the frames of
    ``results``."""
    success = float(np.mean([r.success for r in results]))
    nn = 1000 * float(np.nanmean(np.concatenate([r.nn_distance_m for r in results])))
    unseen = float(np.nanmean(np.concatenate([r.unseen_share for r in results])))
    resampled = 1000 * float(np.nanmean(np.concatenate([r.resampled_nn_m for r in results])))
    return success, nn, unseen, resampled


def rows(task: str, robot: str, n_sources: int, n_placements: int, workers: int) -> list[dict]:
    """The rows of one task × arm: the recorded floor, then each VAO variant."""
    (sources,) = run_jobs(collect, [(task, robot, n_sources)], 1)
    with tempfile.TemporaryDirectory() as d:
        generated = generate_from(
            sources, Path(d) / f"{task}-{robot}", random_placements(task, n_placements), tuple(VAO_VARIANTS)
        )
    by_id = {s.meta.episode_id: s for s in sources}
    results = replay_parallel(sources + generated, by_id, workers=workers)
    groups: dict[str, list[ReplayResult]] = {}
    for e, r in zip(sources + generated, results, strict=True):
        groups.setdefault(vao_variant(e) if e.meta.lineage.generated else "recorded", []).append(r)
    _, floor, floor_unseen, resampled = fidelity(groups["recorded"])
    out = []
    for variant in ("recorded", *VAO_VARIANTS):
        success, nn, unseen, _ = fidelity(groups[variant])
        out.append(
            {
                "task": task,
                "robot": robot,
                "variant": variant,
                "n": len(groups[variant]),
                "success": success,
                "nn_mm": nn,
                "floor_mm": floor,
                "resampled_mm": resampled,
                "unseen": unseen,
                "floor_unseen": floor_unseen,
            }
        )
    return out


def table(found: list[dict]) -> str:
    head = (
        f"{'task':14}{'robot':9}{'vao':10}{'n':>4}{'success':>9}{'nn mm':>8}{'floor':>7}{'×floor':>8}"
        f"{'resampled':>10}{'×resampled':>11}{'unseen':>8}{'floor':>7}  goal (unseen, ×floor, ×resampled)"
    )
    lines = [head]
    for r in found:
        ratio, ratio_resampled = r["nn_mm"] / r["floor_mm"], r["nn_mm"] / r["resampled_mm"]
        goal = ""
        if r["variant"] == "fused":
            marks = [r["unseen"] <= UNSEEN_GOAL, ratio <= NN_GOAL_RATIO, ratio_resampled <= NN_GOAL_RATIO]
            goal = ", ".join("met" if m else "not met" for m in marks)
        lines.append(
            f"{r['task']:14}{r['robot']:9}{r['variant']:10}{r['n']:4d}{r['success']:9.0%}{r['nn_mm']:8.2f}"
            f"{r['floor_mm']:7.2f}{ratio:8.2f}{r['resampled_mm']:10.2f}{ratio_resampled:11.2f}"
            f"{r['unseen']:8.1%}{r['floor_unseen']:7.1%}  {goal}"
        )
    return "\n".join(lines)


def settings(args: argparse.Namespace) -> dict:
    return {"sources": args.sources, "placements": args.placements, "points": POINTS}


def recorded_pairs(args: argparse.Namespace) -> dict[str, dict]:
    """``task/robot`` -> its record (rows, commit, date, minutes) measured at ``args``' settings."""
    if not RECORD_JSON.is_file():
        return {}
    found = json.loads(RECORD_JSON.read_text())
    return found["pairs"] if found.get("settings") == settings(args) else {}


def record(pairs: dict[str, dict], args: argparse.Namespace) -> None:
    """``pairs`` to the JSON record and its markdown (each written whole, then renamed over the old)."""
    doc = {"settings": settings(args), "pairs": pairs}
    write_atomic(RECORD_JSON, json.dumps(doc, indent=1) + "\n")
    runs = sorted({(p["commit"], p["date"]) for p in pairs.values()})
    minutes = sum(p["minutes"] for p in pairs.values())
    found = [r for key in sorted(pairs) for r in pairs[key]["rows"]]
    write_atomic(
        RECORD,
        "# Generated wrist demos replayed in simulation: observation fidelity per VAO variant\n\n"
        f"Produced by `bench/sim_generated.py --record --sources {args.sources} --placements "
        f"{args.placements}` (each task × arm recorded as it finishes) at commit(s) "
        f"{', '.join(f'{c} ({d})' for c, d in runs)} on {platform.machine()} "
        f"({platform.processor() or 'cpu'}), {minutes:.0f} min in all.\n\n"
        "Per task and arm, scripted-expert sources are generated anew with the manipulated object moved "
        "(`rest: static`, wrist camera, 512 points) once per VAO variant, and every episode is replayed "
        "with the object placed as its placement says. `nn`: symmetric mean nearest-neighbour distance "
        "between the generated wrist cloud and the one the simulator renders at the same frame; "
        "`unseen`: share of generated points the replayed camera could not see. `recorded` is the floor: "
        "the sources themselves replayed as recorded (the very view they recorded, sampled the same way); "
        "`resampled` is the floor of any cloud made from other views: another farthest-point sample of "
        "the rendered view. Variants: `off` (no VAO), `on` (the paper's crop to the view), `zbuffer` "
        "(+ occlusion), `fused` (+ fill from the scene fused over the source's frames). Goal for the best "
        f"variant: unseen ≤ {UNSEEN_GOAL:.0%} and nn ≤ {NN_GOAL_RATIO}× the floor.\n\n```\n"
        + table(found)
        + "\n```\n",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(generated_tasks()), choices=generated_tasks())
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    parser.add_argument("--sources", type=int, default=2)
    parser.add_argument("--placements", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--record", action="store_true", help=f"record into {RECORD.relative_to(ROOT)}")
    args = parser.parse_args()
    pairs = recorded_pairs(args) if args.record else {}
    for task in args.tasks:
        for robot in args.robots:
            key = f"{task}/{robot}"
            if key in pairs:
                print(f"{key}: recorded at {pairs[key]['commit']}, skipped")
                continue
            start = time.perf_counter()
            found = rows(task, robot, args.sources, args.placements, args.workers)
            print(table(found), flush=True)
            if args.record:
                minutes = (time.perf_counter() - start) / 60
                pairs[key] = {
                    "rows": found,
                    "commit": commit(),
                    "date": str(datetime.date.today()),
                    "minutes": minutes,
                }
                record(pairs, args)


if __name__ == "__main__":
    main()
