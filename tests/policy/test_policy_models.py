"""Shapes and frames through the encoders, the UNet and the DDIM sampler; the published sizes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.policy.support import tiny_dp3, tiny_idp3
from umigen.policy import make_config, make_policy
from umigen.policy.common import conv
from umigen.policy.common.unet import ConditionalUnet1D
from umigen.policy.dp3.modeling_dp3 import DP3PointEncoder
from umigen.policy.idp3.modeling_idp3 import MultiStagePointEncoder


def _obs(b: int, to: int, n: int, c: int = 3, s: int = 10) -> dict[str, torch.Tensor]:
    return {"point_cloud": torch.randn(b, to, n, c), "agent_pos": torch.randn(b, to, s)}


@pytest.mark.parametrize(
    "encoder",
    [DP3PointEncoder(3, (64, 128, 256), 64), MultiStagePointEncoder(3, 32, 4, 128)],
    ids=["dp3", "idp3"],
)
def test_point_encoders_map_clouds_to_order_invariant_features(encoder: torch.nn.Module) -> None:
    points = torch.randn(5, 100, 3)
    out = encoder(points)
    assert out.shape == (5, 64 if isinstance(encoder, DP3PointEncoder) else 128)
    shuffled = encoder(points[:, torch.randperm(100)])
    torch.testing.assert_close(shuffled, out, rtol=1e-5, atol=1e-5)
    # features depend on the geometry: a translated cloud encodes differently
    assert not torch.allclose(encoder(points + 0.5), out)


def test_dp3_encoder_is_the_published_mlp() -> None:
    enc = DP3PointEncoder(3, (64, 128, 256), 64)
    kinds = [type(m).__name__ for m in enc.mlp]
    assert kinds == ["Linear", "LayerNorm", "ReLU"] * 3
    assert [m.out_features for m in enc.mlp if isinstance(m, torch.nn.Linear)] == [64, 128, 256]
    assert [type(m).__name__ for m in enc.projection] == ["Linear", "LayerNorm"]


@pytest.mark.parametrize(("k", "stride", "pad"), [(5, 1, 2), (3, 2, 1), (1, 1, 0)])
@pytest.mark.parametrize("batch", [1, 64])  # one chunk; a batch forced onto the same path
def test_small_input_convolutions_match_torch(
    k: int, stride: int, pad: int, batch: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(conv, "SMALL_ROWS", 10**9)  # the matrix-product path at every batch size
    fast, ref = conv.Conv1d(12, 16, k, stride, pad), torch.nn.Conv1d(12, 16, k, stride, pad)
    ref.load_state_dict(fast.state_dict())
    x = torch.randn(batch, 12, 8, requires_grad=True)
    torch.testing.assert_close(fast(x), ref(x), rtol=1e-5, atol=1e-5)
    (g_fast,) = torch.autograd.grad(fast(x).square().sum(), x)
    (g_ref,) = torch.autograd.grad(ref(x).square().sum(), x)
    torch.testing.assert_close(g_fast, g_ref, rtol=1e-4, atol=1e-4)
    up, up_ref = conv.ConvTranspose1d(16, 16, 4, 2, 1), torch.nn.ConvTranspose1d(16, 16, 4, 2, 1)
    up_ref.load_state_dict(up.state_dict())
    y = torch.randn(batch, 16, 4)
    torch.testing.assert_close(up(y), up_ref(y), rtol=1e-5, atol=1e-5)
    assert up(y).shape == (batch, 16, 8)


@pytest.mark.parametrize("pad", ["same", "valid"])
def test_a_convolution_padded_by_name_is_torch_s(pad: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(conv, "SMALL_ROWS", 10**9)
    fast, ref = conv.Conv1d(12, 16, 3, padding=pad), torch.nn.Conv1d(12, 16, 3, padding=pad)
    ref.load_state_dict(fast.state_dict())
    x = torch.randn(2, 12, 8)
    torch.testing.assert_close(fast(x), ref(x))


def test_unet_shapes_and_cached_film_match_the_plain_forward() -> None:
    unet = ConditionalUnet1D(10, 40, (16, 32, 64), kernel_size=5, n_groups=8, step_embed_dim=16).eval()
    x, cond = torch.randn(3, 16, 10), torch.randn(3, 40)
    t = torch.tensor([90, 50, 0])
    out = unet(x, t, cond)
    assert out.shape == (3, 16, 10)
    films = unet.film(torch.tensor([90, 50, 0]), cond)  # per block (K=3, B=3, 2C, 1)
    for k in range(3):
        cached = unet.denoise(x[k : k + 1], [f[k, k : k + 1] for f in films])
        torch.testing.assert_close(cached, out[k : k + 1], rtol=1e-5, atol=1e-5)
    assert not torch.allclose(unet(x, t, torch.randn(3, 40)), out)  # FiLM conditions the output


@pytest.mark.parametrize("make", [tiny_dp3, tiny_idp3], ids=["dp3", "idp3"])
def test_policy_loss_and_action_shapes(make) -> None:
    config = make()
    policy = make_policy(config)
    n, h = config.shape_meta.num_points, config.horizon
    batch = {"obs": _obs(4, 2, n), "action": torch.randn(4, h, 10)}
    loss = policy.compute_loss(batch)
    assert loss.ndim == 0 and loss.item() > 0
    loss.backward()
    assert all(p.grad is not None for p in policy.point_encoder.parameters())
    obs = _obs(2, 2, n)
    chunk = policy.eval().predict_action_chunk(obs, torch.Generator().manual_seed(0))
    assert chunk.shape == (2, h, 10)
    actions = policy.predict_action(obs, torch.Generator().manual_seed(0))
    assert actions.shape == (2, config.n_action_steps, 10)
    torch.testing.assert_close(actions, chunk[:, 1 : 1 + config.n_action_steps])  # from the last obs


def test_sampling_is_seeded_and_clipped_to_the_action_limits() -> None:
    policy = make_policy(tiny_dp3()).eval()
    lo, hi = torch.zeros(10), torch.linspace(1.0, 2.0, 10)
    policy.normalizer.fit(
        {
            "action": (lo.numpy(), hi.numpy()),
            "agent_pos": (lo.numpy(), hi.numpy()),
            "point_cloud": (lo[:3].numpy(), hi[:3].numpy()),
        }
    )
    obs = _obs(1, 2, 32)
    a = policy.predict_action_chunk(obs, torch.Generator().manual_seed(7))
    b = policy.predict_action_chunk(obs, torch.Generator().manual_seed(7))
    c = policy.predict_action_chunk(obs, torch.Generator().manual_seed(8))
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert not torch.allclose(a, c)
    assert torch.all(a >= lo - 1e-5) and torch.all(a <= hi + 1e-5)  # clip_sample keeps [-1, 1]


@pytest.mark.parametrize("batch", [1, 3])
def test_traced_inference_gives_the_eager_actions_and_follows_weight_updates(batch: int) -> None:
    policy = make_policy(tiny_dp3()).eval()
    obs = _obs(batch, 2, 32)

    def chunk(traced: bool) -> torch.Tensor:
        policy.traced_inference = traced
        return policy.predict_action_chunk(obs, torch.Generator().manual_seed(3))

    torch.testing.assert_close(chunk(True), chunk(False), rtol=1e-5, atol=1e-6)
    with torch.no_grad():
        for w in policy.unet.parameters():
            w.mul_(0.9)
    torch.testing.assert_close(chunk(True), chunk(False), rtol=1e-5, atol=1e-6)
    policy.to(torch.float64)  # new weight tensors: the traces are dropped, not reused
    obs = {k: v.double() for k, v in obs.items()}
    torch.testing.assert_close(chunk(True), chunk(False), rtol=1e-9, atol=1e-12)


def test_scheduler_is_ddim_with_the_published_steps() -> None:
    dp3 = make_policy(tiny_dp3())
    assert type(dp3.scheduler).__name__ == "DDIMScheduler"
    assert dp3.scheduler.config.num_train_timesteps == 100
    assert dp3.scheduler.config.prediction_type == "sample"
    assert dp3.scheduler.timesteps.tolist() == [80, 60, 40, 20, 0]  # the cpu preset's 5 DDIM steps
    published = make_policy(make_config("dp3", "published", down_dims=(16, 32)))
    assert published.scheduler.timesteps.tolist() == [90, 80, 70, 60, 50, 40, 30, 20, 10, 0]
    assert make_policy(tiny_idp3()).scheduler.config.num_train_timesteps == 50


@pytest.mark.parametrize(
    ("name", "preset", "millions"),
    [("dp3", "published", 255.2), ("dp3", "cpu", 5.4), ("idp3", "published", 68.8), ("idp3", "cpu", 5.9)],
)
def test_preset_sizes(name: str, preset: str, millions: float) -> None:
    with torch.device("meta"):
        policy = make_policy(make_config(name, preset))
    assert sum(p.numel() for p in policy.parameters()) / 1e6 == pytest.approx(millions, abs=0.05)


def test_published_presets_keep_the_papers_hyperparameters() -> None:
    dp3, idp3 = make_config("dp3", "published"), make_config("idp3", "published")
    assert (dp3.horizon, dp3.n_obs_steps, dp3.n_action_steps, dp3.down_dims) == (16, 2, 8, (512, 1024, 2048))
    assert (dp3.kernel_size, dp3.n_groups, dp3.encoder_output_dim, dp3.num_inference_steps) == (5, 8, 64, 10)
    assert (idp3.down_dims, idp3.n_action_steps, idp3.shape_meta.num_points) == ((256, 512, 1024), 15, 4096)
    assert idp3.points.frame == "cam" and idp3.depth_range_m is not None and idp3.voxel_m > 0


def test_the_package_exports_each_lazily_imported_name() -> None:
    import umigen.policy

    assert umigen.policy.__all__ == sorted(umigen.policy._EXPORTS)
    assert all(callable(getattr(umigen.policy, name)) for name in umigen.policy.__all__)


def test_importing_the_package_loads_no_heavy_dependency() -> None:
    code = "import sys, umigen.policy; print(sorted({'torch', 'diffusers', 'lance'} & set(sys.modules)))"
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    assert out.stdout.strip() == "[]"
