"""One depth frame → one fixed-size cloud: no-return pixels never count, whatever the depth range."""

from __future__ import annotations

import numpy as np
import pytest

from schemas import Intrinsics
from umigen.calibration.cloud import frame_cloud

CAMERA = Intrinsics(width=640, height=480, fx=600.0, fy=600.0, cx=320.0, cy=240.0)


@pytest.mark.parametrize("near", [0.0, 0.1])
def test_pixels_without_a_return_do_not_set_the_sampling(near):
    depth = np.full((480, 640), 0.5, dtype=np.float32)
    depth[:, :200] = 0.0  # no return
    cloud, count = frame_cloud(depth, None, CAMERA, (near, 2.0), points=1024, voxel_m=0.004)
    assert count == 1024
    np.testing.assert_allclose(cloud[:, 2], 0.5, atol=1e-6)  # every point on the plane, none at the camera
