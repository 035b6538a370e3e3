"""Ingest speed: frames/s from a 640×480 session folder to a stored episode (4096 points per frame).

Goal: ≥ 60 frames/s on one core (twice the L515's 30 fps); printed both per wall second and per second of
this process's CPU time, which a loaded machine inflates less. Also compares the farthest-point-sampling
libraries on the same points: fpsample's QuickFPS (what UMIGen uses) vs Open3D's legacy
``farthest_point_down_sample``. Run pinned to one core: ``taskset -c 0 .venv/bin/python bench/ingest.py
[--record]`` (``--record``: append the figures, commit and date to ``docs/results/bench.md``).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.record import Figure, machine, record
from storage import materialise
from umigen.calibration import IngestOptions, calibrate_session
from umigen.example import make_example_sessions
from umigen.geometry import farthest_point_indices
from umigen.io.session_folder import read_session

INGEST_GOAL_FPS = 60


def stage_times(session: Path, points: int) -> dict[str, float]:
    rec = read_session(session)
    n = rec.num_frames
    t0 = time.perf_counter()
    for i in range(n):
        rec.depth_m(i)
        if rec.has_color():
            rec.color(i)
    t_decode = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    ep = calibrate_session(rec, options=IngestOptions(points=points))
    t_cal = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        materialise(d, [ep])
        t_write = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return {"frames": n, "decode": t_decode, "calibrate": t_cal, "write": t_write, "cpu": cpu}


def fps_comparison(repeats: int = 5) -> list[Figure]:
    import open3d as o3d

    rng = np.random.default_rng(0)
    figures = []
    for m in (5_000, 20_000, 50_000):
        pts = rng.random((m, 3))
        q, o = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            farthest_point_indices(pts, 1024)
            q.append(time.perf_counter() - t0)
            pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
            t0 = time.perf_counter()
            pcd.farthest_point_down_sample(1024)
            o.append(time.perf_counter() - t0)
        qm, om = statistics.median(q) * 1e3, statistics.median(o) * 1e3
        print(f"  FPS {m:6d} → 1024: fpsample {qm:6.1f} ms   Open3D legacy {om:6.1f} ms   (×{om / qm:.1f})")
        figures.append(Figure(f"FPS {m} → 1024 (fpsample)", "ms", qm))
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help="append the figures to docs/results/bench.md")
    args = parser.parse_args()
    load = machine()
    with tempfile.TemporaryDirectory() as d:
        (session,) = make_example_sessions(Path(d), n_demos=1)
        runs = [stage_times(session, 4096) for _ in range(3)]
    n = runs[0]["frames"]
    total = statistics.median(r["calibrate"] + r["write"] for r in runs)
    decode = statistics.median(r["decode"] for r in runs)
    print(f"ingest, 640×480 depth + colour, 4096 points per frame, {n} frames (median of {len(runs)})")
    print(f"  PNG decode alone      : {n / decode:6.1f} frames/s")
    print(
        f"  session → stored      : {n / total:6.1f} frames/s  (goal ≥ 60 on one core; ×{n / total / 30:.2f} the camera's 30 fps)"
    )
    cpu = statistics.median(r["cpu"] for r in runs)
    print(f"  session → stored, per CPU second (this process's CPU time): {n / cpu:6.1f} frames/s")
    figures = [
        Figure("ingest: session → stored", "frames/s", n / total, min_value=INGEST_GOAL_FPS),
        Figure("ingest: session → stored, per CPU second", "frames/s", n / cpu),
    ]
    figures += fps_comparison()
    if args.record:
        record(
            "Ingest (bench/ingest.py)",
            "taskset -c 0 bench/ingest.py",
            f"a 640×480 depth + colour session folder of {n} frames to a stored episode of 4096 points per "
            f"frame, median of {len(runs)} runs (goal: ≥ {INGEST_GOAL_FPS} frames/s on one core); FPS of "
            "uniform random points.",
            figures,
            len(runs),
            load,
        )


if __name__ == "__main__":
    main()
