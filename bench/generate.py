"""Generation speed beside DemoGen's own generator, measured side by side in one run.

VAO off, on DemoGen's flower job (3 sources × 16 placements = 48 demos, 4,976 frames, DemoGen's
stepwise replanning): each round runs DemoGen's ``time_demogen.py loop|e2e`` and our ``time_umigen.py
loop|e2e`` (each a new process timing itself in-process, imports excluded; ``bench/demogen.py``),
interleaved; printed are both medians and DemoGen's over ours (goals: loop ≥ 3×, end to end ≥ 6×).

VAO on (no DemoGen counterpart), on the synthetic wrist scene with 20k points per frame → 1024 and 72
placements (as many variants as Kiwi's 8 placements × 9 perturbations): ms per generated frame for each
sampler (``vao.sampler``) with and without z-buffer occlusion (goal ≤ 2 ms), wall time and this
process's CPU time (which a loaded machine inflates less), and each sampler's quality
without occlusion: over generated frames, its coverage radius (the farthest any visible point lies from
the sample) relative to exact FPS's (goal within 1.1×), the visible set being the same spec's output
with as many points as are visible.

Run: ``.venv/bin/python bench/generate.py [--rounds 5] [--record]`` (``--record``: append the figures,
commit and date to ``docs/results/bench.md``).
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
import typing
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench import demogen
from bench.record import Figure, interleaved, machine, record
from schemas.generation import VaoSpec
from tests.generation.synthetic import INTRINSICS, T_EE_CAM, synthetic_episode, synthetic_spec
from umigen.generation import expand_variants, generate_variants
from umigen.generation.annotate import annotation_from_spec
from umigen.generation.sources import source_episode

SAMPLERS = typing.get_args(VaoSpec.model_fields["sampler"].annotation)
IN_POINTS, OUT_POINTS = 20_000, 1024
MS_PER_FRAME_GOAL = 2.0
COVERAGE_GOAL = 1.1


def umigen_s(mode: str) -> float:
    """Seconds our generator takes on flower in-process, imports excluded (``time_umigen.py``)."""
    return demogen.timed_s(Path(sys.executable), ROOT / "bench" / "time_umigen.py", "umigen", mode)


def vao_off(rounds: int) -> list[Figure]:
    demogen.require()
    sides = {
        "DemoGen loop": lambda: demogen.in_process_s("loop"),
        "UMIGen loop": lambda: umigen_s("loop"),
        "DemoGen e2e": lambda: demogen.in_process_s("e2e"),
        "UMIGen e2e": lambda: umigen_s("e2e"),
    }
    times = interleaved(rounds, sides)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"VAO off, DemoGen's flower job (48 demos, 4,976 frames), medians of {rounds} interleaved rounds")
    for k, v in times.items():
        print(f"  {k:13s} runs: " + ", ".join(f"{t:.2f}" for t in v) + " s")
    return [
        Figure("VAO off: generation loop", "s", med["UMIGen loop"], med["DemoGen loop"], speedup_goal=3.0),
        Figure("VAO off: end to end (written)", "s", med["UMIGen e2e"], med["DemoGen e2e"], speedup_goal=6.0),
    ]


@functools.cache
def wrist_scene():
    """The synthetic wrist scene at ``IN_POINTS`` points per frame, built once per run."""
    return synthetic_episode(points_per_frame=IN_POINTS, grid=131, cube_points=1_500)


def wrist_job(variants: int, occlusion: str, sampler: str, points: int = OUT_POINTS):
    """The synthetic wrist scene at ``IN_POINTS`` points per frame and a spec of ``variants``
    placements: (source, annotation, variants, spec)."""
    ep = wrist_scene()
    vao = {
        "enabled": True,
        "intrinsics": INTRINSICS.model_dump(),
        "camera": {"mount": "wrist", "T_ee_cam": T_EE_CAM.tolist()},
        "depth_range_m": [0.05, 0.6],
        "occlusion": occlusion,
        "sampler": sampler,
    }
    rng = np.random.default_rng(0)
    placements = [
        {"cube": [float(x), float(y), 0.0, 0.0]} for x, y in rng.uniform(-0.05, 0.05, (variants, 2))
    ]
    spec = synthetic_spec(vao=vao, placements=placements, points=points)
    src = source_episode(ep, spec)
    return src, annotation_from_spec(spec, 0, 1, src, "bench"), expand_variants(spec), spec


def coverage_radius(points: np.ndarray, sample: np.ndarray) -> float:
    """The farthest any of ``points`` (M, 3) lies from its nearest sample (K, 3)."""
    d, _ = cKDTree(sample).query(points)
    return float(d.max())


def sample_quality(samples: dict[str, list], variants: int) -> dict[str, list[float]]:
    """Per sampler, its coverage radius over each generated frame's visible set (occlusion none)
    relative to exact FPS's (``samples``: sampler → its generated episodes)."""
    src, ann, vs, spec = wrist_job(variants, "none", "exact", points=IN_POINTS)
    visible = generate_variants(src, ann, vs, spec)
    ratios: dict[str, list[float]] = {s: [] for s in samples if s != "exact"}
    for b, vis_ep in enumerate(visible):
        for t in range(vis_ep.length):
            m = int(vis_ep.point_count[t])
            if m <= OUT_POINTS:
                continue
            pts = vis_ep.point_cloud[t, :m, :3]
            exact = samples["exact"][b]
            r_exact = coverage_radius(pts, exact.point_cloud[t, : exact.point_count[t], :3])
            for s in ratios:
                ep = samples[s][b]
                ratios[s].append(coverage_radius(pts, ep.point_cloud[t, : ep.point_count[t], :3]) / r_exact)
    return ratios


def timed_generation(
    job: tuple, out: dict[str, list], cpu: dict[str, list[float]], key: str
) -> Callable[[], float]:
    """A side of ``interleaved``: generate ``job`` (source, annotation, variants, spec), keep its
    episodes in ``out[key]`` and the CPU seconds it took in ``cpu[key]``, return the wall seconds."""

    def run() -> float:
        t0, c0 = time.perf_counter(), time.process_time()
        out[key] = generate_variants(*job)
        cpu.setdefault(key, []).append(time.process_time() - c0)
        return time.perf_counter() - t0

    return run


def vao_on(rounds: int, variants: int) -> list[Figure]:
    print(f"VAO on, {IN_POINTS} points in → {OUT_POINTS}, {variants} variants, medians of {rounds} rounds")
    figures = []
    for occlusion in ("none", "zbuffer"):
        jobs = {s: wrist_job(variants, occlusion, s) for s in SAMPLERS}
        frames = len(jobs["exact"][2]) * jobs["exact"][0].episode.length
        out: dict[str, list] = {}
        cpu: dict[str, list[float]] = {}
        times = interleaved(rounds, {s: timed_generation(jobs[s], out, cpu, s) for s in SAMPLERS})
        # the visible set is each sampler's own under z-buffering (a thinned cloud occludes otherwise):
        # its quality is measured on the plain crop
        quality = sample_quality(out, variants) if occlusion == "none" else {}
        for s in SAMPLERS:
            ms = statistics.median(times[s]) * 1e3 / frames
            cpu_ms = statistics.median(cpu[s]) * 1e3 / frames
            figures += [
                Figure(f"VAO on ({occlusion}), sampler {s}", "ms/frame", ms, max_value=MS_PER_FRAME_GOAL),
                Figure(f"VAO on ({occlusion}), sampler {s}, CPU time", "ms/frame", cpu_ms),
            ]
            print(figures[-2].line())
            print(figures[-1].line())
            if s in quality:
                q = np.asarray(quality[s])
                figures.append(
                    Figure(
                        f"VAO on ({occlusion}), sampler {s}: coverage / exact's",
                        "",
                        float(np.median(q)),
                        max_value=COVERAGE_GOAL,
                    )
                )
                print(figures[-1].line() + f"  (p90 {np.percentile(q, 90):.2f}, worst {q.max():.2f})")
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--variants", type=int, default=72, help="variants per source (Kiwi: 8 × 9)")
    parser.add_argument("--record", action="store_true", help="append the figures to docs/results/bench.md")
    args = parser.parse_args()
    load = machine()
    figures = vao_off(args.rounds)
    for f in figures:
        print(f.line())
    figures += vao_on(max(1, args.rounds // 2), args.variants)
    if args.record:
        record(
            "Generation (bench/generate.py)",
            f"bench/generate.py --rounds {args.rounds} --variants {args.variants}",
            "VAO off: DemoGen's flower job (48 demos, 4,976 frames), DemoGen's own generator and ours each "
            "in a new process timing itself, imports excluded, interleaved; VAO on: the synthetic wrist "
            f"scene, {IN_POINTS} → {OUT_POINTS} points, {args.variants} variants, ms per generated frame and "
            "each sampler's coverage radius relative to exact FPS (median over frames).",
            figures,
            args.rounds,
            load,
        )


if __name__ == "__main__":
    main()
