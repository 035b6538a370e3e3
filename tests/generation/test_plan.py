"""Replanned motion: every plan ends at its goal, in both styles, whatever the displacement."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from umigen.generation.plan import Z_STEP_M, stepwise_positions

offsets = st.floats(-0.2, 0.2, allow_nan=False)


@given(st.tuples(offsets, offsets, offsets), st.integers(1, 40), st.booleans())
def test_a_stepwise_plan_ends_at_its_displacement(d, n, xy_first):
    plan = stepwise_positions(np.array(d), n, xy_first)
    assert plan.shape == (n, 3)
    np.testing.assert_allclose(plan[-1], d, atol=1e-12)


def test_a_tall_lift_still_moves_sideways_on_its_last_frame():
    d = np.array([0.1, 0.0, 0.06])  # 4 z steps of 15 mm wanted, 3 frames given
    plan = stepwise_positions(d, 3, xy_first=False)
    assert plan[0, 2] == Z_STEP_M and plan[1, 2] == d[2] and not plan[:2, :2].any()  # z first, in 2
    np.testing.assert_allclose(plan[-1], d, atol=1e-12)  # then the whole xy move
