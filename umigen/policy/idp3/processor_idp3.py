"""iDP3's observation preprocessing on camera-frame clouds: drop points outside the depth range (the
spurious far readings egocentric views catch), thin to one point per voxel, farthest-point sample to N.

Raw frames (M, 6) in the ``cam`` frame (OpenCV: z forward) → policy input (N, C).
"""

from __future__ import annotations

from schemas.policy import IDP3Config
from umigen.policy.common.points import CloudProcessor, Step, clip_depth, voxel_sample


def make_processor(config: IDP3Config) -> CloudProcessor:
    steps: list[Step] = []
    if config.depth_range_m is not None:
        steps.append(clip_depth(*config.depth_range_m))
    if config.voxel_m > 0:
        steps.append(voxel_sample(config.voxel_m))
    return CloudProcessor(steps, config.shape_meta.num_points, config.shape_meta.point_channels)
