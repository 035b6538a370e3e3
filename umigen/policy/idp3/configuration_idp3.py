"""iDP3 presets: ``published`` (the paper's UNet [256, 512, 1024], 4096 points) and ``cpu``.

Both read the wrist camera's own view in the camera frame, clip its depth to [0.01, 0.5] m (iDP3's
close-range camera; see ``IDP3Config``), thin it to 5 mm voxels and draw N of the survivors at random;
iDP3 executes 15 of its 16 predicted actions and trains its DDIM scheduler on 50 steps.

| preset    | down_dims        | encoder width | DDIM steps | points | params |
|-----------|------------------|---------------|------------|--------|--------|
| published | [256, 512, 1024] | 128           | 10         | 4096   | 68.8 M |
| cpu       | [64, 128, 256]   | 64            | 5          | 512    | 5.9 M  |

The multi-stage encoder costs ~0.26 M multiply-adds per point at width 128 (six times DP3's), hence
the narrower cpu encoder (its action-chunk latency: ``docs/performance.md``, ``bench/policy.py``).
"""

from __future__ import annotations

from typing import Any

from schemas.policy import Camera, Frame, IDP3Config, PointCloudConfig, Preset, ShapeMeta

DOWN_DIMS: dict[str, tuple[int, ...]] = {"published": (256, 512, 1024), "cpu": (64, 128, 256)}
INFERENCE_STEPS: dict[str, int] = {"published": 10, "cpu": 5}
NUM_POINTS: dict[str, int] = {"published": 4096, "cpu": 512}
ENCODER_HIDDEN: dict[str, int] = {"published": 128, "cpu": 64}


def make_config(
    preset: Preset = "cpu",
    *,
    state_dim: int = 10,
    action_dim: int = 10,
    num_points: int | None = None,
    camera: Camera = "wrist",
    frame: Frame = "cam",
    color: bool = False,
    **overrides: Any,
) -> IDP3Config:
    """An iDP3 config for ``preset``; ``overrides`` replace any other IDP3Config field."""
    meta = ShapeMeta.make(num_points or NUM_POINTS[preset], state_dim, action_dim, color)
    if frame != "cam":
        overrides.setdefault("depth_range_m", None)
    fields = {
        "points": PointCloudConfig(camera=camera, frame=frame),
        "down_dims": DOWN_DIMS[preset],
        "num_inference_steps": INFERENCE_STEPS[preset],
        "encoder_hidden_dim": ENCODER_HIDDEN[preset],
    }
    return IDP3Config(shape_meta=meta, **{**fields, **overrides})
