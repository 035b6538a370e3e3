"""Cost of the cached-result format (JSON + Arrow + CRC-32) against the raw pickle it replaced,
on one generate branch's result (9 episodes, 115 frames, 1024 points, base and camera clouds).

Interleaved rounds in one run, each side through a file as Prefect does; prints each side's median
write (dumps + file) and read (file + loads; the new side also has the key store's check of the file)
and their ratio.

    .venv/bin/python bench/result_format.py [--rounds 15]
"""

from __future__ import annotations

import argparse
import pickle
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from schemas import Episode, EpisodeMeta, Lineage
from tasks import result_format
from tasks.caching import _check_result, _checked


def branch(frames: int = 115, points: int = 1024, n: int = 9) -> list[Episode]:
    rng = np.random.default_rng(0)
    return [
        Episode(
            meta=EpisodeMeta(
                episode_id=f"gen-src-p000-q{q}", lineage=Lineage(generated=True, perturbation_id=q)
            ),
            point_cloud=rng.normal(size=(frames, points, 6)).astype(np.float32),
            point_cloud_cam=rng.normal(size=(frames, points, 6)).astype(np.float32),
            agent_pos=rng.normal(size=(frames, 10)).astype(np.float32),
            action=rng.normal(size=(frames, 10)).astype(np.float32),
            ee_pose=rng.normal(size=(frames, 7)).astype(np.float32),
            cam_pose=rng.normal(size=(frames, 7)).astype(np.float32),
            gripper=rng.random(frames).astype(np.float32),
        )
        for q in range(n)
    ]


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    value = branch()
    times: dict[str, list[float]] = {
        k: [] for k in ("pickle dumps", "data dumps", "pickle loads", "data loads")
    }
    with tempfile.TemporaryDirectory() as tmp:
        old, new = Path(tmp) / "pickle", Path(tmp) / "data"
        for _ in range(args.rounds):  # as Prefect writes and reads a cached result: through a file
            times["pickle dumps"].append(
                _time(lambda: old.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)))
            )
            times["pickle loads"].append(_time(lambda: pickle.loads(old.read_bytes())))
            times["data dumps"].append(_time(lambda: new.write_bytes(result_format.dumps(value))))

            def hit() -> None:
                _checked.clear()  # a new process: the key store checks the file once
                _check_result(new)
                result_format.loads(new.read_bytes())

            times["data loads"].append(_time(hit))
    size = len(result_format.dumps(value)) / 1e6
    print(f"one branch result: {size:.1f} MB; medians of {args.rounds} interleaved rounds")
    for side in ("dumps", "loads"):
        old, new = statistics.median(times[f"pickle {side}"]), statistics.median(times[f"data {side}"])
        print(f"{side}: pickle {old * 1e3:.1f} ms, data {new * 1e3:.1f} ms, ratio {new / old:.2f}")


if __name__ == "__main__":
    main()
