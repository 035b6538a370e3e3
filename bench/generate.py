"""Generation speed against DemoGen on the same input (flower: 3 sources × 16 = 48 demos, 4,976 frames).

DemoGen's figures, measured on this machine with its own generator (``demogen.py``): the generation
loop takes about 13 ms per demo (≈ 8,000 frames/s) and writing its zarr + hdf5 output about 70 ms more
per demo (≈ 1,200 frames/s end to end). Printed here: frames/s of UMIGen's loop alone and end to end
into Lance, VAO off, with the ratios to those figures; and ms per frame with VAO on (20k points in →
1024 out; plain and zbuffer; exact FPS vs FPS after a voxel thinning shared by every variant), with the
voxel sampler's quality as its coverage radius relative to exact FPS.

Run: ``.venv/bin/python bench/generate.py`` (medians of ``--repeats`` runs).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from storage import materialise
from tests.generation.demogen_reference import DATA, demogen_spec
from tests.generation.synthetic import INTRINSICS, T_EE_CAM, synthetic_episode, synthetic_spec
from umigen.generation import expand_variants, load_job
from umigen.generation.annotate import annotation_from_spec
from umigen.generation.sources import source_episode
from umigen.generation.synthesize import generate_variants

DEMOGEN_LOOP_FPS = 8_000.0
DEMOGEN_END_TO_END_FPS = 1_200.0


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_vao_off(repeats: int) -> None:
    job = load_job(DATA / "flower_spec.json", demogen_spec("flower", "linear"))
    frames = sum(s.episode.length for s in job.sources) * len(job.variants)

    def loop():
        return [e for i in range(len(job.sources)) for e in job.generate(i)]

    loop()
    t_loop = median_time(loop, repeats)

    def end_to_end():
        with tempfile.TemporaryDirectory() as d:
            j = load_job(DATA / "flower_spec.json", demogen_spec("flower", "linear"))
            materialise(d, [e for i in range(len(j.sources)) for e in j.generate(i)], tag="bench")

    t_e2e = median_time(end_to_end, repeats)
    print(f"VAO off, flower, {len(job.variants) * len(job.sources)} demos, {frames} frames")
    print(
        f"  loop alone : {frames / t_loop:9.0f} frames/s  ({t_loop * 1e3:.0f} ms)  ×{frames / t_loop / DEMOGEN_LOOP_FPS:.1f} DemoGen's loop"
    )
    print(
        f"  end to end : {frames / t_e2e:9.0f} frames/s  ({t_e2e * 1e3:.0f} ms)  ×{frames / t_e2e / DEMOGEN_END_TO_END_FPS:.1f} DemoGen's end to end (goal ×5)"
    )


def coverage_radius(points: np.ndarray, sample: np.ndarray) -> float:
    d, _ = cKDTree(sample).query(points)
    return float(d.max())


def bench_vao_on(repeats: int, variants: int) -> None:
    ep = synthetic_episode(points_per_frame=20_000, grid=131, cube_points=1_500)
    vao = {
        "enabled": True,
        "intrinsics": INTRINSICS.model_dump(),
        "camera": {"mount": "wrist", "T_ee_cam": T_EE_CAM.tolist()},
        "depth_range_m": [0.05, 0.6],
    }
    rng = np.random.default_rng(0)
    placements = [
        {"cube": [float(x), float(y), 0.0, 0.0]} for x, y in rng.uniform(-0.05, 0.05, (variants, 2))
    ]
    print(f"VAO on, {ep.point_count[0]} points in → 1024, {variants} variants × {ep.length} frames")
    results = {}
    for occlusion in ("none", "zbuffer"):
        for sampler in ("exact", "voxel"):
            spec = synthetic_spec(
                vao=vao | {"occlusion": occlusion, "sampler": sampler}, placements=placements, points=1024
            )
            src = source_episode(ep, spec)
            ann = annotation_from_spec(spec, 0, 1, src, "bench")
            vs = expand_variants(spec)
            out = []
            t = median_time(lambda: out.append(generate_variants(src, ann, vs, spec)), repeats)  # noqa: B023
            results[(occlusion, sampler)] = out[-1]
            ms = t * 1e3 / (len(vs) * ep.length)
            print(f"  occlusion={occlusion:7s} sampler={sampler:5s}: {ms:6.2f} ms/frame (goal ≤ 2)")
    print(
        f"  voxel sampler quality: coverage radius / exact FPS's = {sample_quality(ep):.2f} (median over frames; 1 = as good)"
    )


def sample_quality(ep, voxel_m: float = 0.004) -> float:
    """Coverage radius of the voxel sampler's output over a frame's visible set, relative to exact FPS."""
    from umigen.generation.vao import visible_points
    from umigen.geometry import farthest_point_indices, invert, pose7_to_matrix, voxel_downsample_indices

    ratios = []
    for t in range(0, ep.length, 3):
        m = ep.point_count[t]
        xyz = ep.point_cloud[t, :m, :3].astype(np.float64)
        T_cam_base = invert(pose7_to_matrix(ep.cam_pose[t]))
        cam = xyz @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
        vis = visible_points(cam, INTRINSICS, (0.05, 0.6))
        if len(vis) <= 1024:
            continue
        exact = vis[farthest_point_indices(xyz[vis], 1024)]
        keep = voxel_downsample_indices(xyz, voxel_m)
        kvis = keep[visible_points(cam[keep], INTRINSICS, (0.05, 0.6))]
        thinned = kvis[farthest_point_indices(xyz[kvis], 1024)]
        ratios.append(coverage_radius(xyz[vis], xyz[thinned]) / coverage_radius(xyz[vis], xyz[exact]))
    return float(np.median(ratios))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--variants", type=int, default=72, help="variants per source (Kiwi: 8 × 9)")
    args = parser.parse_args()
    bench_vao_off(args.repeats)
    bench_vao_on(max(1, args.repeats // 2), args.variants)


if __name__ == "__main__":
    main()
