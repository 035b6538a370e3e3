"""Persistent voxels: what several frames see at one place is kept, once; what one frame alone sees is not."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from umigen.geometry import persistent_voxel_indices, voxel_downsample_indices

VOXEL_M = 0.01


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_a_voxel_is_kept_once_exactly_when_enough_frames_see_it(seed, min_frames):
    rng = np.random.default_rng(seed)
    cells = np.stack(np.unravel_index(rng.choice(40**3, 30, replace=False), (40, 40, 40)), 1) - 20  # distinct
    n = 400
    cell = rng.integers(0, len(cells), n)
    points = (cells[cell] + rng.uniform(0.05, 0.95, (n, 3))) * VOXEL_M
    frame = rng.integers(0, 8, n)
    kept = persistent_voxel_indices(points, frame, VOXEL_M, min_frames)
    views = {c: len(set(frame[cell == c])) for c in set(cell)}
    assert sorted(cell[kept]) == sorted(c for c, v in views.items() if v >= min_frames)
    for i in kept:  # the first point of its voxel
        assert i == np.flatnonzero(cell == cell[i])[0]


def test_with_one_frame_asked_it_is_the_voxel_thinning():
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.2, 0.2, (500, 3))
    frame = rng.integers(0, 5, 500)
    np.testing.assert_array_equal(
        persistent_voxel_indices(points, frame, VOXEL_M, 1), voxel_downsample_indices(points, VOXEL_M)
    )
