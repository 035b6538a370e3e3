"""DP3 on this CPU: training step time, inference latency per action chunk, loader vs training step.

    python bench/policy.py [--threads 2] [--quick] [--no-malloc-tuning]

Re-executes itself with glibc's malloc tuned (``umigen.policy.runtime``) unless ``--no-malloc-tuning``.
Every figure is the median of several runs after warm-up. Printed:

1. train step (batch 64, 512 points, horizon 16) for the ``cpu`` and ``published`` presets;
2. inference latency per action chunk (batch 1) of the DP3 ``cpu`` preset at 5 and 10 DDIM steps
   against the unoptimised path (stock convolutions, FiLM recomputed every step), of the iDP3 ``cpu``
   preset (512 points) and of DP3 ``published``;
3. loader: one batch of 64 windows from memory and from Lance, per-row ``take`` against one batched
   ``take``, and how many batches the loader makes while one training step runs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import lance
import numpy as np
import pyarrow as pa
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from schemas.policy import TrainConfig
from umigen.geometry import matrix_to_rot6d
from umigen.policy import make_config, make_policy, reexec_with_malloc_tuning
from umigen.policy.common import conv
from umigen.policy.common.diffusion import Diffusion3DPolicy
from umigen.policy.data import TrainingData
from umigen.policy.factory import make_processor

BATCH = 64
POINTS = 512
RAW_POINTS = 1024


def median_s(fn: Callable[[], object], repeats: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def fake_batch(policy: Diffusion3DPolicy, batch: int) -> dict:
    c = policy.config
    return {
        "obs": {
            "point_cloud": torch.rand(batch, c.n_obs_steps, c.shape_meta.num_points, 3),
            "agent_pos": torch.rand(batch, c.n_obs_steps, c.shape_meta.state_dim),
        },
        "action": torch.rand(batch, c.horizon, c.shape_meta.action_dim),
    }


def train_step_s(preset: str, repeats: int) -> float:
    policy = make_policy(make_config("dp3", preset, num_points=POINTS))
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    batch = fake_batch(policy, BATCH)

    def step() -> None:
        loss = policy.compute_loss(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    return median_s(step, repeats)


def unoptimised_chunk(policy: Diffusion3DPolicy, obs: dict) -> torch.Tensor:
    """The textbook loop: the UNet's plain forward (FiLM from scratch) at every DDIM step."""
    with torch.inference_mode():
        cond = policy.encode_obs(obs)
        x = torch.randn(1, policy.config.horizon, policy.config.shape_meta.action_dim)
        for t in policy.scheduler.timesteps:
            x = policy.scheduler.step(policy.unet(x, t, cond), t, x).prev_sample
        return x


def inference_ms(preset: str, steps: int, repeats: int, optimised: bool = True, name: str = "dp3") -> float:
    policy = make_policy(make_config(name, preset, num_points=POINTS, num_inference_steps=steps)).eval()
    obs = fake_batch(policy, 1)["obs"]
    if optimised:
        return 1e3 * median_s(lambda: policy.predict_action(obs), repeats, warmup=3)
    small_rows = conv.SMALL_ROWS
    conv.SMALL_ROWS = 0  # stock nn.Conv1d / nn.ConvTranspose1d everywhere
    try:
        return 1e3 * median_s(lambda: unoptimised_chunk(policy, obs), repeats, warmup=3)
    finally:
        conv.SMALL_ROWS = small_rows


def write_dataset(root: Path, episodes: int, length: int) -> str:
    """A synthetic frames.lance: ``episodes`` × ``length`` frames of RAW_POINTS-point clouds."""
    rng = np.random.default_rng(0)
    rot6d = matrix_to_rot6d(np.eye(3)).astype(np.float32)
    cloud = pa.list_(pa.float32(), RAW_POINTS * 6)
    for e in range(episodes):
        n = length
        xyz = rng.normal(size=(n, 3)).astype(np.float32).cumsum(0) * 0.01
        state = np.hstack([xyz, np.tile(rot6d, (n, 1)), np.zeros((n, 1), np.float32)])
        points = rng.uniform(0, 1, size=(n, RAW_POINTS * 6)).astype(np.float32)
        table = pa.table(
            {
                "episode_id": pa.array([f"ep{e:04d}"] * n),
                "frame": pa.array(np.arange(n, dtype=np.int32)),
                "point_cloud": pa.FixedSizeListArray.from_arrays(pa.array(points.ravel()), RAW_POINTS * 6),
                "agent_pos": pa.array(list(state), pa.list_(pa.float32())),
                "action": pa.array(list(state), pa.list_(pa.float32())),
                "point_count": pa.array(np.full(n, RAW_POINTS, np.int32)),
            }
        ).cast(
            pa.schema(
                [
                    ("episode_id", pa.string()),
                    ("frame", pa.int32()),
                    ("point_cloud", cloud),
                    ("agent_pos", pa.list_(pa.float32())),
                    ("action", pa.list_(pa.float32())),
                    ("point_count", pa.int32()),
                ]
            )
        )
        lance.write_dataset(table, root / "frames.lance", mode="create" if e == 0 else "append")
    return str(root)


def loader_figures(uri: str, out_dir: Path, repeats: int) -> dict[str, float]:
    policy = make_config("dp3", "cpu", num_points=POINTS)
    figures = {}
    for loader in ("memory", "lance"):
        config = TrainConfig(dataset=uri, out_dir=out_dir, policy=policy, batch_size=BATCH, loader=loader)
        t0 = time.perf_counter()
        data = TrainingData(config, make_processor(policy))
        figures[f"{loader}_open_s"] = time.perf_counter() - t0
        steps = iter(range(10**9))
        figures[f"{loader}_batch_s"] = median_s(lambda d=data, s=steps: d.batch(next(s)), repeats)
    ds = lance.dataset(f"{uri}/frames.lance")
    rows = np.sort(np.random.default_rng(1).choice(ds.count_rows(), 128, replace=False))
    figures["take_per_row_s"] = median_s(
        lambda: [ds.take([int(r)], columns=["point_cloud"]) for r in rows], 3
    )
    figures["take_batched_s"] = median_s(lambda: ds.take(rows, columns=["point_cloud"]), 3)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="fewer repeats, no published training step")
    parser.add_argument("--no-malloc-tuning", action="store_true")
    args = parser.parse_args()
    if not args.no_malloc_tuning:
        reexec_with_malloc_tuning()
    torch.set_num_threads(args.threads)
    r = 3 if args.quick else 7
    print(f"torch {torch.__version__}, {args.threads} threads, malloc tuned: {not args.no_malloc_tuning}")

    print("\n1. training step (batch 64, 512 points, horizon 16)")
    cpu_step = train_step_s("cpu", r)
    print(f"   cpu        [64,128,256]     {cpu_step:7.3f} s/step  {1 / cpu_step:6.2f} steps/s")
    if not args.quick:
        pub_step = train_step_s("published", 3)
        print(f"   published  [512,1024,2048]  {pub_step:7.3f} s/step  {1 / pub_step:6.2f} steps/s")
        print(f"   ratio published / cpu: {pub_step / cpu_step:.1f}x")

    print("\n2. inference per action chunk (batch 1)")
    for threads in sorted({1, args.threads}):
        torch.set_num_threads(threads)
        fast5 = inference_ms("cpu", 5, 5 * r)
        fast10 = inference_ms("cpu", 10, 5 * r)
        slow10 = inference_ms("cpu", 10, 2 * r, optimised=False)
        print(f"   {threads} thread(s): cpu  5 steps {fast5:6.1f} ms | 10 steps {fast10:6.1f} ms |", end="")
        print(f" 10 steps unoptimised {slow10:6.1f} ms ({slow10 / fast10:.1f}x slower)")
        idp3 = inference_ms("cpu", 5, 5 * r, name="idp3")
        print(f"   {threads} thread(s): idp3 cpu 5 steps {idp3:6.1f} ms")
    torch.set_num_threads(args.threads)
    pub = inference_ms("published", 10, r)
    print(f"   published 10 steps ({args.threads} threads): {pub:7.1f} ms")

    print("\n3. loader (batch 64 windows of 2 obs + 16 actions, 1024 → 512 points)")
    with tempfile.TemporaryDirectory() as tmp:
        uri = write_dataset(Path(tmp) / "ds", episodes=20 if args.quick else 50, length=200)
        f = loader_figures(uri, Path(tmp) / "run", 5 * r)
    for loader in ("memory", "lance"):
        batch_s = f[f"{loader}_batch_s"]
        print(
            f"   {loader:6s}: open {f[f'{loader}_open_s']:6.2f} s, batch {1e3 * batch_s:7.2f} ms "
            f"({BATCH / batch_s:8.0f} windows/s) = {cpu_step / batch_s:6.1f} batches per cpu train step"
        )
    per_row, batched = f["take_per_row_s"], f["take_batched_s"]
    print(
        f"   lance take of 128 rows: per row {1e3 * per_row:.1f} ms, batched {1e3 * batched:.1f} ms", end=""
    )
    print(f" ({per_row / batched:.1f}x)")


if __name__ == "__main__":
    sys.exit(main())
