"""The spatial experiment's placement regions (``umigen.sim.spec``, ``TaskSpec.region``), measured: the
scripted Panda expert's success over an n × n grid spanning each task's region (corners and edges
included), each trial with the object placed within ±1.5 cm of its grid point, and where the placed
object appears in the wrist camera's first frame at the region's centre and corners (pixel of its
centre, and its share of the image), to show the view differs across the region.

Run: ``MUJOCO_GL=egl .venv/bin/python bench/spatial_workspace.py [--tasks Lift PickPlaceCan CloseDrawer]
[--grid 7] [--workers 2] [--record]``; ``--record`` writes ``docs/results/spatial_workspace.{json,md}`` (the tasks measured replace their
earlier records).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from schemas.placement import Placement
from umigen.geometry.camera import project_points
from umigen.geometry.transforms import apply, invert
from umigen.sim.collect import episode_seed, expert_rollout
from umigen.sim.parallel import run_jobs
from umigen.sim.placement import PlacedEnv, place_at, region_of
from umigen.sim.sim_env import SimEnv

RADIUS_M = 0.015
RECORD = ROOT / "docs" / "results" / "spatial_workspace.md"
SPATIAL_TASKS = ("Lift", "PickPlaceCan", "CloseDrawer")


def grid(task: str, n: int) -> list[tuple[float, float]]:
    r = region_of(task)
    xs = np.linspace(r.xy_min[0], r.xy_max[0], n)
    ys = np.linspace(r.xy_min[1], r.xy_max[1], n)
    return [(float(x), float(y)) for x in xs for y in ys]


def successes(task: str, points: list[tuple[float, float]], seed: int) -> list[bool]:
    """The expert's success at each point (one trial each, within ±1.5 cm), no cameras."""
    with SimEnv(task, "Panda", views=(), seed=seed) as env:
        out = []
        for i, xy in enumerate(points):
            placed = PlacedEnv(env, Placement(xy=xy, radius_m=(RADIUS_M, RADIUS_M)))
            out.append(expert_rollout(placed, episode_seed(seed, i))[0])
        return out


def wrist_views(task: str, points: list[tuple[float, float]]) -> list[dict]:
    """Pixel of the placed object's centre in the wrist camera's first frame, and its depth."""
    with SimEnv(task, "Panda", views=("wrist",), camera_size=84) as env:
        rows = []
        for xy in points:
            env.reset(seed=0)
            place_at(env, np.asarray(xy))
            frame = env.frames["wrist"]
            centre = env.object_poses()[region_of(task).object][:3, 3]
            uv, z = project_points(apply(invert(frame.T_base_cam), centre[None]), frame.intrinsics)
            rows.append(
                {"xy": list(xy), "pixel": [round(float(v), 1) for v in uv[0]], "depth_m": float(z[0])}
            )
        return rows


def measure(task: str, n: int, workers: int) -> dict:
    points = grid(task, n)
    chunks = [points[k::workers] for k in range(workers)]
    start = time.perf_counter()
    results = run_jobs(successes, [(task, c, 100 + k) for k, c in enumerate(chunks)], workers)
    ok = {tuple(xy): s for c, r in zip(chunks, results, strict=True) for xy, s in zip(c, r, strict=True)}
    region = region_of(task)
    (x0, y0), (x1, y1) = region.xy_min, region.xy_max
    corners = [region.centre, (x0, y0), (x0, y1), (x1, y0), (x1, y1)]
    (views,) = run_jobs(wrist_views, [(task, corners)], 1)
    failed = [list(xy) for xy in points if not ok[xy]]
    return {
        "task": task,
        "region": region.describe(),
        "object": region.object,
        "trials": len(points),
        "successes": len(points) - len(failed),
        "failed_at": failed,
        "wrist_first_frame": views,
        "minutes": (time.perf_counter() - start) / 60,
    }


def markdown(found: list[dict], n: int) -> str:
    lines = [
        "# The spatial experiment's placement regions, measured",
        "",
        f"Produced by `bench/spatial_workspace.py --record --grid {n}`. Per task, the scripted Panda expert "
        f"once at each point of a {n} × {n} grid spanning the region (corners and edges included), the "
        "object placed uniformly within ±1.5 cm of the point; and where the placed object's centre lies in "
        "the wrist camera's first frame (84 × 84 px) with the object at the region's centre and corners (a pixel outside 0–84: not in view).",
        "",
        "| task | object | region | expert successes | failed at (x, y) |",
        "|---|---|---|---|---|",
    ]
    for r in found:
        failed = ", ".join(f"({x:.3f}, {y:.3f})" for x, y in r["failed_at"]) or "none"
        lines.append(
            f"| {r['task']} | {r['object']} | {r['region']} | {r['successes']}/{r['trials']} | {failed} |"
        )
    lines += [
        "",
        "| task | object at (x, y) | its centre in the wrist image (u, v) px | depth (m) |",
        "|---|---|---|---|",
    ]
    for r in found:
        for v in r["wrist_first_frame"]:
            x, y = v["xy"]
            u, w = v["pixel"]
            lines.append(f"| {r['task']} | ({x:.3f}, {y:.3f}) | ({u:.1f}, {w:.1f}) | {v['depth_m']:.3f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(SPATIAL_TASKS), choices=list(SPATIAL_TASKS))
    parser.add_argument("--grid", type=int, default=7)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--record", action="store_true")
    args = parser.parse_args()
    found = []
    for task in args.tasks:
        r = measure(task, args.grid, args.workers)
        print(
            f"{task}: {r['successes']}/{r['trials']} in {r['region']}; failed at {r['failed_at']}", flush=True
        )
        found.append(r)
    if args.record:  # the tasks measured now replace their earlier records; the others are kept
        path = RECORD.with_suffix(".json")
        kept = {r["task"]: r for r in (json.loads(path.read_text()) if path.is_file() else [])}
        kept |= {r["task"]: r for r in found}
        found = [kept[t] for t in SPATIAL_TASKS if t in kept]
        path.write_text(json.dumps(found, indent=1) + "\n")
        RECORD.write_text(markdown(found, args.grid))


if __name__ == "__main__":
    main()
