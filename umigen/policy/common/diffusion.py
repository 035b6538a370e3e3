"""What DP3 and iDP3 share: observation encoding, the diffusion loss and DDIM sampling.

Batch layout (``shape_meta``; B batch, To = ``n_obs_steps``, H = ``horizon``):

- ``obs.point_cloud`` (B, To, N, C) in the configured frame, ``obs.agent_pos`` (B, To, S)
- ``action`` (B, H, A), raw units (the policy normalises inside)

Tensors may live on any device; random draws use the ``generator`` given, which must be on the same
device as the batch.

Each of the To frames is encoded to ``encoder_output_dim + state_mlp_dims[-1]`` features; their
concatenation is the UNet's global condition. The observation encoding and every block's FiLM
parameters are computed once per action chunk, not once per denoising step, and in eval mode the
denoising pass runs as a TorchScript trace (one per input shape and device; it shares the module's
weights, so it follows weight updates): faster per step than eager on a CPU at batch 1, where the UNet
is dominated by per-operator overhead (``docs/performance.md``; ``bench/policy.py`` prints both).
``traced_inference = False`` turns it off.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Callable, Sequence

import torch
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from torch import nn

from schemas.policy import DiffusionPolicyConfig
from umigen.policy.common.normalizer import Normalizer
from umigen.policy.common.unet import ConditionalUnet1D
from umigen.policy.constants import ACTION, OBS, OBS_POINTS, OBS_STATE

log = logging.getLogger(__name__)


def state_mlp(in_dim: int, dims: tuple[int, ...]) -> nn.Sequential:
    """DP3's state encoder: Linear + ReLU for every width but the last, then a final Linear."""
    layers: list[nn.Module] = []
    for d in dims[:-1]:
        layers += [nn.Linear(in_dim, d), nn.ReLU()]
        in_dim = d
    layers.append(nn.Linear(in_dim, dims[-1]))
    return nn.Sequential(*layers)


class _Denoise(nn.Module):
    """``unet.denoise`` as a module's ``forward``, for tracing."""

    def __init__(self, unet: ConditionalUnet1D) -> None:
        super().__init__()
        self.unet = unet

    def forward(self, sample: torch.Tensor, films: list[torch.Tensor]) -> torch.Tensor:
        return self.unet.denoise(sample, films)


class Diffusion3DPolicy(nn.Module):
    """A point-cloud diffusion policy; subclasses provide ``point_encoder`` ((M, N, C) → (M, F))."""

    traced_inference: bool = True

    def __init__(self, config: DiffusionPolicyConfig, point_encoder: nn.Module) -> None:
        super().__init__()
        self.config = config
        self._traced: dict[tuple, Callable[..., torch.Tensor]] = {}  # see _denoiser; not weights
        meta = config.shape_meta
        dims = {ACTION: meta.action_dim, OBS_STATE: meta.state_dim}
        if config.normalize_points:
            dims[OBS_POINTS] = 3
        self.normalizer = Normalizer(dims)
        self.point_encoder = point_encoder
        self.state_encoder = state_mlp(meta.state_dim, config.state_mlp_dims)
        feature_dim = config.encoder_output_dim + config.state_mlp_dims[-1]
        self.unet = ConditionalUnet1D(
            action_dim=meta.action_dim,
            global_cond_dim=feature_dim * config.n_obs_steps,
            down_dims=config.down_dims,
            kernel_size=config.kernel_size,
            n_groups=config.n_groups,
            step_embed_dim=config.diffusion_step_embed_dim,
        )
        self.scheduler = DDIMScheduler(**config.scheduler.model_dump())
        self.scheduler.set_timesteps(config.num_inference_steps)

    def encode_obs(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """``obs`` (B, To', ...) with To' >= To → global condition (B, To * F) of the first To frames."""
        to = self.config.n_obs_steps
        points, state = obs[OBS_POINTS][:, :to], obs[OBS_STATE][:, :to]
        if self.normalizer.has(OBS_POINTS):
            points = self.normalizer.normalize(OBS_POINTS, points)
        state = self.normalizer.normalize(OBS_STATE, state)
        b = points.shape[0]
        features = torch.cat(
            [self.point_encoder(points.flatten(0, 1)), self.state_encoder(state.flatten(0, 1))], dim=-1
        )
        return features.reshape(b, -1)

    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> torch.Tensor:
        """Denoising loss of one batch: MSE against the clean actions (``sample``) or the noise."""
        actions = self.normalizer.normalize(ACTION, batch[ACTION])
        cond = self.encode_obs(batch[OBS])
        dev = actions.device
        noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype, device=dev)
        steps = self.config.scheduler.num_train_timesteps  # the scheduler's own (it is built from it)
        t = torch.randint(0, steps, (actions.shape[0],), generator=generator, device=dev)
        # diffusers annotates timesteps as IntTensor (int32); it takes any integer tensor (randint's int64)
        noisy = self.scheduler.add_noise(actions, noise, t)  # pyright: ignore[reportArgumentType]
        pred = self.unet(noisy, t, cond)
        target = actions if self.config.scheduler.prediction_type == "sample" else noise
        return nn.functional.mse_loss(pred, target)

    @torch.inference_mode()
    def predict_action_chunk(
        self, obs: dict[str, torch.Tensor], generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """The whole denoised horizon (B, H, A) in raw action units, by DDIM from Gaussian noise."""
        cond = self.encode_obs(obs)
        meta, h = self.config.shape_meta, self.config.horizon
        shape = (cond.shape[0], h, meta.action_dim)
        x = torch.randn(shape, generator=generator, dtype=cond.dtype, device=cond.device)
        timesteps = self.scheduler.timesteps
        films = self.unet.film(timesteps.to(cond.device), cond)
        denoise = self._denoiser(x, [f[0] for f in films])
        for k, t in enumerate(timesteps):
            out = denoise(x, [f[k] for f in films])
            x = self.scheduler.step(out, int(t), x, return_dict=False)[0]  # (prev_sample, pred_original)
        return self.normalizer.unnormalize(ACTION, x)

    def _denoiser(
        self, sample: torch.Tensor, films: list[torch.Tensor]
    ) -> Callable[[torch.Tensor, Sequence[torch.Tensor]], torch.Tensor]:
        """``unet.denoise``, traced for this input shape and device when in eval mode."""
        if self.training or not self.traced_inference:
            return self.unet.denoise
        key = (tuple(sample.shape), sample.dtype, str(sample.device), tuple(f.shape for f in films))
        traced = self._traced
        if key not in traced:
            with warnings.catch_warnings():
                # shape tests, fixed per key (TracerWarning is public API; torch re-exports it implicitly)
                warnings.simplefilter("ignore", torch.jit.TracerWarning)  # pyright: ignore[reportPrivateImportUsage]
                warnings.simplefilter("ignore", DeprecationWarning)  # torch 2.13 deprecates jit.trace
                try:
                    module = torch.jit.trace(_Denoise(self.unet), (sample, films), check_trace=False)
                    assert isinstance(module, torch.jit.ScriptModule), "a traced nn.Module is a ScriptModule"
                    traced[key] = module
                except (AttributeError, RuntimeError) as err:  # a torch without (working) tracing
                    log.warning("denoising runs eagerly (slower per step): tracing failed: %s", err)
                    traced[key] = self.unet.denoise
        return traced[key]

    def _apply(self, fn: Callable[[torch.Tensor], torch.Tensor], recurse: bool = True) -> Diffusion3DPolicy:
        self._traced.clear()  # .to() / .float() replace the weights the traces hold
        return super()._apply(fn, recurse)

    def predict_action(
        self, obs: dict[str, torch.Tensor], generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """The ``n_action_steps`` actions (B, n_action_steps, A) to execute from the last observed frame."""
        start = self.config.n_obs_steps - 1
        return self.predict_action_chunk(obs, generator)[:, start : start + self.config.n_action_steps]
