"""DP3 presets: ``published`` (the paper's UNet, for GPU machines) and ``cpu`` (trainable on a CPU).

| preset    | down_dims         | DDIM steps | points | params (A = S = 10) |
|-----------|-------------------|------------|--------|---------------------|
| published | [512, 1024, 2048] | 10         | 512    | 255.2 M             |
| cpu       | [64, 128, 256]    | 5          | 512    | 5.4 M               |

Both keep DP3's point encoder, kernel 5, horizon 16, 2 observation steps, 8 executed actions and 100
DDIM training steps. ``cpu`` trains and acts on a CPU; its five DDIM steps instead of ten halve the
latency of an action chunk for a small loss of success. Train-step and action-chunk timings of both,
and the success rates of five and ten steps, are in ``docs/performance.md`` (``bench/policy.py``
measures them again). The number of steps is an inference-time choice:
``load_policy(path, num_inference_steps=10)``.
"""

from __future__ import annotations

from typing import Any

from schemas.policy import Camera, DP3Config, Frame, PointCloudConfig, Preset, ShapeMeta

DOWN_DIMS: dict[str, tuple[int, ...]] = {"published": (512, 1024, 2048), "cpu": (64, 128, 256)}
INFERENCE_STEPS: dict[str, int] = {"published": 10, "cpu": 5}
NUM_POINTS: dict[str, int] = {"published": 512, "cpu": 512}


def make_config(
    preset: Preset = "cpu",
    *,
    state_dim: int = 10,
    action_dim: int = 10,
    num_points: int | None = None,
    camera: Camera = "wrist",
    frame: Frame = "base",
    color: bool = False,
    **overrides: Any,
) -> DP3Config:
    """A DP3 config for ``preset``; ``overrides`` replace any other DP3Config field."""
    meta = ShapeMeta.make(num_points or NUM_POINTS[preset], state_dim, action_dim, color)
    fields = {
        "points": PointCloudConfig(camera=camera, frame=frame),
        "down_dims": DOWN_DIMS[preset],
        "num_inference_steps": INFERENCE_STEPS[preset],
    }
    return DP3Config(shape_meta=meta, **{**fields, **overrides})
