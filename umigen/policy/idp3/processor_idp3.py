"""iDP3's observation preprocessing, in iDP3's own order, on the camera's own view in its frame: drop
points outside the depth range (the spurious far readings egocentric views catch), thin to one point per
voxel, then a uniform random choice of N points, drawn anew each time (iDP3 samples every training
batch afresh; at inference each observation draws its own).

Raw frames (M, 6) in the ``cam`` frame (OpenCV: z forward) → policy input (N, C). Nothing here reads
the base frame: the cloud needs no calibration and keeps whatever the camera sees (the table too).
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
    meta = config.shape_meta
    return CloudProcessor(steps, meta.num_points, meta.point_channels, sampling="random")
