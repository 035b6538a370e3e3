"""Hypothesis strategies for geometry property tests: random rigid transforms in batches, points."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

BATCH_SHAPES = st.sampled_from([(), (1,), (3,), (2, 4)])


@st.composite
def transforms(draw, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``T_a_b`` (*shape, 4, 4): uniformly random rotations and translations within a metre."""
    shape = draw(BATCH_SHAPES) if shape is None else shape
    n = int(np.prod(shape)) if shape else 1
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    T[:, :3, 3] = rng.uniform(-1.0, 1.0, (n, 3))
    T[:, 3, 3] = 1.0
    return T.reshape(*shape, 4, 4)


def points(n: int = 16):
    """(n, 3) points within a metre of the origin."""
    return hnp.arrays(np.float64, (n, 3), elements=st.floats(-1.0, 1.0, allow_nan=False))
