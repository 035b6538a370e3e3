"""DP3 on this CPU: training step before/after, where it goes, processes × threads, inference, loader.

    python bench/policy.py [--threads 1] [--quick] [--published] [--no-malloc-tuning]

Re-executes itself with glibc's malloc tuned (``umigen.policy.runtime``) unless ``--no-malloc-tuning``.
Every figure is the median of several runs after warm-up; before and after run interleaved, round by
round, in the same process. Printed:

1. the ``cpu`` preset's training step (batch 64, 512 points, horizon 16) before (AdamW's per-parameter
   loop, an EMA rebuilding its parameter lists and making two passes, amax pooling) and after (what
   ``umigen.policy.train`` runs: fused AdamW, the EMA's kept lists and one ``lerp``, max pooling); its
   arithmetic (torch's flop counter) against a plain matrix product's rate; where the step goes
   (memory-loader batch, encoder, UNet, optimiser, EMA); with ``--published`` the ``published``
   preset's step (it holds ~5 GB: tuned glibc keeps it until the process ends);
2. training throughput of the whole machine: one process with 1 thread, one with 2, two processes
   with 1 thread each at once (separate processes, interleaved rounds);
3. inference latency per action chunk (batch 1) of the DP3 ``cpu`` preset at 5 and 10 DDIM steps
   against the unoptimised path (stock convolutions, FiLM recomputed every step) and at 5 steps with
   the denoiser eager (not traced), of the iDP3 ``cpu`` preset (512 points) and (``--published``) of DP3
   ``published``; one small-input convolution, stock against ``umigen.policy.common.conv``'s;
4. loader: one batch of 64 windows from memory and from Lance, per-row ``take`` against one batched
   ``take``, and how many batches the loader makes while one training step runs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import lance
import numpy as np
import pyarrow as pa
import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from schemas.policy import EMAConfig, OptimizerConfig, TrainConfig
from umigen.geometry import matrix_to_rot6d
from umigen.policy import make_config, make_policy, reexec_with_malloc_tuning
from umigen.policy.common import conv
from umigen.policy.common.diffusion import Diffusion3DPolicy
from umigen.policy.common.ema import EMA
from umigen.policy.data import TrainingData
from umigen.policy.factory import make_processor
from umigen.policy.training import make_optimizer, train_step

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
    """Median seconds of the library's training step (fused AdamW + EMA) of DP3 ``preset``."""
    return median_s(training_step(preset), repeats)


def training_step(preset: str, before: bool = False) -> Callable[[], None]:
    """One optimisation step + EMA update of a fresh DP3 ``preset`` on a fixed batch, as
    ``umigen.policy.train`` runs it, or (``before``) as it ran before this bench's changes."""
    policy = make_policy(make_config("dp3", preset, num_points=POINTS))
    batch = fake_batch(policy, BATCH)
    ema = EMA(policy, EMAConfig())
    generator = torch.Generator()
    if not before:
        optimizer = make_optimizer(policy, OptimizerConfig())
        return lambda: (train_step(policy, optimizer, batch, 1e-4, generator), ema.update())
    encoder = policy.point_encoder
    encoder.forward = lambda points: encoder.projection(encoder.mlp(points).amax(dim=1))
    c = OptimizerConfig()  # torch's default AdamW on CPU: a loop over the parameters
    optimizer = torch.optim.AdamW(policy.parameters(), lr=c.lr, betas=c.betas, weight_decay=c.weight_decay)
    return lambda: (
        train_step(policy, optimizer, batch, 1e-4, generator),
        ema_update_before(ema, policy),
    )


def ema_update_before(ema: EMA, source: torch.nn.Module) -> None:
    """The EMA update before: both parameter lists rebuilt every step, then a multiply and an add."""
    with torch.no_grad():
        d = ema.decay()
        ema_params = list(ema.model.parameters())
        src_params = [p.detach() for p in source.parameters()]
        torch._foreach_mul_(ema_params, d)
        torch._foreach_add_(ema_params, src_params, alpha=1.0 - d)
        for b_ema, b_src in zip(ema.model.buffers(), source.buffers(), strict=True):
            b_ema.copy_(b_src)
        ema.step += 1


def interleaved_s(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median seconds of each function, run round by round in turn (one warm-up round first)."""
    times: dict[str, list[float]] = {name: [] for name in fns}
    for round_ in range(repeats + 1):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            if round_:
                times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(t) for name, t in times.items()}


def step_flops() -> tuple[float, float]:
    """(whole step, point encoder) GFLOP of one cpu-preset forward + backward (torch's counter)."""
    policy = make_policy(make_config("dp3", "cpu", num_points=POINTS))
    with FlopCounterMode(display=False) as counter:
        policy.compute_loss(fake_batch(policy, BATCH)).backward()
    encoder = sum(counter.get_flop_counts().get(type(policy.point_encoder).__name__, {}).values())
    return counter.get_total_flops() / 1e9, encoder / 1e9


def matmul_gflops(repeats: int) -> float:
    """GFLOP/s of one (65536 × 128) @ (128 × 256) product: the encoder's largest layer."""
    a, w = torch.rand(BATCH * 2 * POINTS, 128), torch.rand(128, 256)
    return 2 * a.shape[0] * 128 * 256 / median_s(lambda: a @ w, repeats) / 1e9


def step_parts_s(data: TrainingData, repeats: int) -> dict[str, float]:
    """Median seconds of each part of the library's cpu-preset step, measured apart."""
    policy = make_policy(make_config("dp3", "cpu", num_points=POINTS))
    batch = fake_batch(policy, BATCH)
    points = batch["obs"]["point_cloud"].flatten(0, 1)
    cond = policy.encode_obs(batch["obs"]).detach()
    t = torch.randint(0, 100, (BATCH,))
    optimizer = make_optimizer(policy, OptimizerConfig())
    ema = EMA(policy, EMAConfig())
    policy.compute_loss(batch).backward()  # gradients for the optimiser to apply
    steps = iter(range(10**9))
    parts = {
        "loader batch": lambda: data.batch(next(steps)),
        "encoder fwd+bwd": lambda: policy.point_encoder(points).sum().backward(),
        "UNet fwd+bwd": lambda: policy.unet(batch["action"], t, cond).sum().backward(),
        "optimiser": optimizer.step,
        "EMA": ema.update,
    }
    return interleaved_s(parts, repeats)


def worker(steps: int, threads: int) -> None:
    """``--worker``: run ``steps`` library training steps after two warm-up ones; print steps/s."""
    torch.set_num_threads(threads)
    step = training_step("cpu")
    step(), step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    print(json.dumps({"steps_per_s": steps / (time.perf_counter() - t0)}))


def throughput(layout: tuple[int, int], steps: int) -> float:
    """Steps/s of ``processes`` × ``threads`` (``layout``) workers running at once, summed."""
    processes, threads = layout
    cmd = [sys.executable, __file__, "--worker", str(steps), "--threads", str(threads)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(processes)]
    return sum(json.loads(p.communicate()[0].splitlines()[-1])["steps_per_s"] for p in procs)


def layouts_steps_per_s(rounds: int, steps: int) -> dict[tuple[int, int], float]:
    """Median machine throughput of each (processes, threads) layout, over interleaved rounds."""
    layouts = [(1, 1), (1, 2), (2, 1)]
    rates: dict[tuple[int, int], list[float]] = {layout: [] for layout in layouts}
    for _ in range(rounds):
        for layout in layouts:
            rates[layout].append(throughput(layout, steps))
    return {layout: statistics.median(r) for layout, r in rates.items()}


def unoptimised_chunk(policy: Diffusion3DPolicy, obs: dict) -> torch.Tensor:
    """The textbook loop: the UNet's plain forward (FiLM from scratch) at every DDIM step."""
    with torch.inference_mode():
        cond = policy.encode_obs(obs)
        x = torch.randn(1, policy.config.horizon, policy.config.shape_meta.action_dim)
        for t in policy.scheduler.timesteps:
            x = policy.scheduler.step(policy.unet(x, t, cond), t, x).prev_sample
        return x


def inference_ms(
    preset: str, steps: int, repeats: int, optimised: bool = True, name: str = "dp3", traced: bool = True
) -> float:
    policy = make_policy(make_config(name, preset, num_points=POINTS, num_inference_steps=steps)).eval()
    policy.traced_inference = traced
    obs = fake_batch(policy, 1)["obs"]
    if optimised:
        return 1e3 * median_s(lambda: policy.predict_action(obs), repeats, warmup=3)
    small_rows = conv.SMALL_ROWS
    conv.SMALL_ROWS = 0  # stock nn.Conv1d / nn.ConvTranspose1d everywhere
    try:
        return 1e3 * median_s(lambda: unoptimised_chunk(policy, obs), repeats, warmup=3)
    finally:
        conv.SMALL_ROWS = small_rows


def conv_layer_ms(repeats: int) -> tuple[float, float]:
    """(stock, ours) ms of one 256-channel kernel-5 convolution of a (1, 256, 4) input (one chunk)."""
    ours, stock = conv.Conv1d(256, 256, 5, 1, 2), torch.nn.Conv1d(256, 256, 5, 1, 2)
    x = torch.randn(1, 256, 4)
    with torch.inference_mode():
        stock_ms = 1e3 * median_s(lambda: stock(x), repeats, warmup=10)
        ours_ms = 1e3 * median_s(lambda: ours(x), repeats, warmup=10)
    return stock_ms, ours_ms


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


def training_figures(args: argparse.Namespace, r: int) -> float:
    """Section 1; returns the library step's median seconds."""
    print(
        f"\n1. training step, cpu preset (batch {BATCH}, {POINTS} points, horizon 16, {args.threads} thread(s))"
    )
    before_after = interleaved_s({"before": training_step("cpu", True), "after": training_step("cpu")}, r)
    before, after = before_after["before"], before_after["after"]
    print(f"   before (AdamW loop, EMA rebuilding its lists, amax)   {before:7.3f} s/step")
    print(
        f"   after  (fused AdamW, EMA's kept lists, max)           {after:7.3f} s/step  ({before / after:.2f}x)"
    )
    total, encoder = step_flops()
    rate = matmul_gflops(r)
    print(
        f"   arithmetic: {total:.1f} GFLOP per step ({encoder:.1f} in the point encoder) = "
        f"{total / after:.0f} GFLOP/s; a plain {BATCH * 2 * POINTS}x128 @ 128x256 product runs at {rate:.0f}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        data = TrainingData(
            TrainConfig(
                dataset=write_dataset(Path(tmp) / "ds", episodes=20, length=200),
                out_dir=Path(tmp) / "run",
                policy=make_config("dp3", "cpu", num_points=POINTS),
                batch_size=BATCH,
            ),
            make_processor(make_config("dp3", "cpu", num_points=POINTS)),
        )
        parts = step_parts_s(data, r)
    listed = ", ".join(f"{name} {1e3 * t:.1f} ms" for name, t in parts.items())
    print(f"   where it goes (measured apart): {listed}; sum {sum(parts.values()):.3f} s")
    if args.published:
        pub_step = train_step_s("published", 3)
        print(
            f"   published  [512,1024,2048]  {pub_step:7.3f} s/step ({pub_step / after:.1f}x the cpu preset)"
        )
    return after


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--published", action="store_true", help="also the published preset (~5 GB)")
    parser.add_argument("--no-malloc-tuning", action="store_true")
    parser.add_argument("--worker", type=int, metavar="STEPS", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if not args.no_malloc_tuning:
        reexec_with_malloc_tuning()
    if args.worker:
        return worker(args.worker, args.threads)
    torch.set_num_threads(args.threads)
    r = 3 if args.quick else 7
    print(f"torch {torch.__version__}, {args.threads} threads, malloc tuned: {not args.no_malloc_tuning}")
    cpu_step = training_figures(args, r)

    print("\n2. training throughput of the machine, cpu preset (steps/s summed over processes)")
    rates = layouts_steps_per_s(rounds=2 if args.quick else 3, steps=10 if args.quick else 20)
    one = rates[(1, 1)]
    for (procs, threads), rate in rates.items():
        print(f"   {procs} process(es) x {threads} thread(s): {rate:5.2f} steps/s ({rate / one:.2f}x)")

    print("\n3. inference per action chunk (batch 1)")
    for threads in sorted({1, args.threads}):
        torch.set_num_threads(threads)
        fast5 = inference_ms("cpu", 5, 5 * r)
        fast10 = inference_ms("cpu", 10, 5 * r)
        slow10 = inference_ms("cpu", 10, 2 * r, optimised=False)
        print(f"   {threads} thread(s): cpu  5 steps {fast5:6.1f} ms | 10 steps {fast10:6.1f} ms |", end="")
        print(f" 10 steps unoptimised {slow10:6.1f} ms ({slow10 / fast10:.1f}x slower)")
        eager5 = inference_ms("cpu", 5, 5 * r, traced=False)
        print(
            f"   {threads} thread(s): cpu  5 steps eager {eager5:6.1f} ms (traced {fast5 / eager5:.2f}x its time)"
        )
        stock, ours = conv_layer_ms(50 * r)
        print(
            f"   {threads} thread(s): conv 256ch k5 T=4: stock {stock:.3f} ms, unfold + linear {ours:.3f} ms"
        )
        idp3 = inference_ms("cpu", 5, 5 * r, name="idp3")
        print(f"   {threads} thread(s): idp3 cpu 5 steps {idp3:6.1f} ms")
    torch.set_num_threads(args.threads)
    if args.published:
        pub = inference_ms("published", 10, r)
        print(f"   published 10 steps ({args.threads} threads): {pub:7.1f} ms")

    print("\n4. loader (batch 64 windows of 2 obs + 16 actions, 1024 → 512 points)")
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
    return None


if __name__ == "__main__":
    sys.exit(main())
