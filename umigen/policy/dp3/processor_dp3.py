"""DP3's observation preprocessing: an optional workspace crop, then farthest-point sampling to N.

Raw frames (M, 6) in the configured frame (usually ``base``) → policy input (N, C).
"""

from __future__ import annotations

from schemas.policy import DP3Config
from umigen.policy.common.points import CloudProcessor, Step, crop_box


def make_processor(config: DP3Config) -> CloudProcessor:
    steps: list[Step] = [crop_box(*config.crop)] if config.crop is not None else []
    return CloudProcessor(steps, config.shape_meta.num_points, config.shape_meta.point_channels)
