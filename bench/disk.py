"""Disk and training-loader cost of the cloud columns: before (``fixed_size_list<float32>[N*6]``) and
after (one compressed frame per row, ``schemas.cloud_column``), against the DP3 zarr export of the
same episodes.

    python bench/disk.py [--dataset URI] [--rounds 5]

Without ``--dataset`` it makes one (once, under ``runs/bench/disk``): the example session ingested
at 1,024 points and ``examples/specs/kiwi.yaml``'s seven relative placements × 9 perturbations
generated with VAO (63 episodes, 2,457 frames). The episodes are read once, then written as a
``frames.lance`` in each layout (and as the zarr DP3 reads). Printed: bytes on disk of each, their
ratio to the zarr; then, interleaved round by round (medians): the memory loader's start (reading and
preparing every frame's cloud: ``umigen.policy.data.TrainingData``) and one batch of 64 windows from
the Lance loader (``loader="lance"``), for the ``cpu`` DP3 preset on each layout.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import lance
import pyarrow as pa

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from schemas.policy import TrainConfig
from storage import read_episodes
from storage.arrow_codec import frames_table
from umigen.io.dp3_zarr import write_dp3_zarr
from umigen.policy import make_config
from umigen.policy.data import TrainingData
from umigen.policy.factory import make_processor

BATCH = 64


def size_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def example_dataset(work: Path) -> str:
    """The generated example dataset (made once): ingest, then kiwi.yaml less its absolute placement."""
    generated = work / "generated"
    if (generated / "frames.lance").is_dir():
        return str(generated)
    work.mkdir(parents=True, exist_ok=True)
    recorded = work / "recorded"
    spec = (ROOT / "examples/specs/kiwi.yaml").read_text()
    spec = spec.replace("../../runs/examples/recorded", str(recorded))
    (work / "kiwi.yaml").write_text("\n".join(line for line in spec.splitlines() if "{at:" not in line))
    umigen = [sys.executable, "-m", "flows.cli"]
    env = {"UMIGEN_RESULTS_DIR": str(work / "results"), "PYTHONPATH": str(ROOT)}
    session = ROOT / "examples/session/kiwi_demo"
    for args in (
        ["ingest", str(session), "--out", str(recorded), "--points", "1024"],
        ["generate", str(work / "kiwi.yaml"), "--out", str(generated)],
    ):
        subprocess.run([*umigen, *args], check=True, cwd=ROOT, env={**os.environ, **env})
    return str(generated)


def write_frames(episodes: list, uri: Path, compact: bool) -> None:
    """``frames.lance`` of ``episodes`` in one layout (what the loader reads)."""
    table = pa.concat_tables([frames_table(e, compact) for e in episodes], promote_options="default")
    lance.write_dataset(table, str(uri / "frames.lance"))


def loader(uri: Path, kind: str, out: Path) -> TrainingData:
    config = TrainConfig(
        dataset=str(uri), out_dir=out, policy=make_config("dp3", "cpu"), batch_size=BATCH, loader=kind
    )
    return TrainingData(config, make_processor(config.policy))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dataset", help="a dataset URI (default: the generated example)")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    dataset = args.dataset or example_dataset(ROOT / "runs/bench/disk")
    episodes = read_episodes(dataset)
    frames = sum(e.length for e in episodes)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        paths = {"before": work / "before", "after": work / "after"}
        for name, path in paths.items():
            write_frames(episodes, path, compact=name == "after")
        zarr = write_dp3_zarr(work / "export.zarr", episodes)
        zarr_bytes = size_bytes(zarr)
        print(f"{dataset}: {len(episodes)} episodes, {frames} frames, {episodes[0].num_points} points")
        print(f"  DP3 zarr export       {zarr_bytes / 1e6:7.1f} MB")
        for name, path in paths.items():
            n = size_bytes(path)
            print(f"  frames.lance {name:7s}  {n / 1e6:7.1f} MB  {n / zarr_bytes:4.1f}x the zarr")
        start: dict[str, list[float]] = {k: [] for k in paths}
        batch: dict[str, list[float]] = {k: [] for k in paths}
        for r in range(args.rounds + 1):  # round 0 warms the page cache and the imports
            for name, path in paths.items():
                t0 = time.perf_counter()
                loader(path, "memory", work / "run")
                t1 = time.perf_counter()
                lazy = loader(path, "lance", work / "run")
                t2 = time.perf_counter()
                lazy.batch(r)
                t3 = time.perf_counter()
                if r:
                    start[name].append(t1 - t0)
                    batch[name].append(t3 - t2)
        print(f"loader, medians of {args.rounds} interleaved rounds (batch {BATCH}, DP3 cpu preset):")
        for name in paths:
            print(
                f"  {name:7s} memory loader start {statistics.median(start[name]):6.3f} s   "
                f"lance loader batch {statistics.median(batch[name]) * 1e3:6.1f} ms"
            )
        shutil.rmtree(work / "run", ignore_errors=True)


if __name__ == "__main__":
    main()
