"""Rigid transforms obey the group laws in every batch shape (jaxlie's manner): composition is
associative, the inverse undoes a transform on either side, applying composes like multiplying, and the
pose7 and rot6d encodings round-trip."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.geometry.strategies import BATCH_SHAPES, points, transforms
from umigen.geometry import (
    apply,
    compose,
    invert,
    matrix_to_pose7,
    matrix_to_rot6d,
    pose7_to_matrix,
    rot6d_to_matrix,
    rotate,
)

EYE = np.eye(4)
settings.register_profile("geometry", max_examples=60, deadline=None)
settings.load_profile("geometry")


@given(st.data())
def test_composition_is_associative(data):
    shape = data.draw(BATCH_SHAPES)
    a, b, c = (data.draw(transforms(shape)) for _ in range(3))
    np.testing.assert_allclose(compose(compose(a, b), c), compose(a, compose(b, c)), atol=1e-12)


@given(transforms())
def test_the_inverse_undoes_a_transform_on_either_side(T):
    np.testing.assert_allclose(compose(T, invert(T)), np.broadcast_to(EYE, T.shape), atol=1e-12)
    np.testing.assert_allclose(compose(invert(T), T), np.broadcast_to(EYE, T.shape), atol=1e-12)
    np.testing.assert_allclose(invert(invert(T)), T, atol=1e-12)


@given(transforms(()), transforms(()))
def test_the_inverse_of_a_composition_reverses_its_order(a, b):
    np.testing.assert_allclose(invert(compose(a, b)), compose(invert(b), invert(a)), atol=1e-12)


@given(transforms(()), transforms(()), points())
def test_applying_a_composition_applies_each_in_turn(T_a_b, T_b_c, p_c):
    p_b = apply(T_b_c, p_c)
    np.testing.assert_allclose(apply(compose(T_a_b, T_b_c), p_c), apply(T_a_b, p_b), atol=1e-12)


@given(transforms(()), points())
def test_a_rigid_transform_keeps_distances(T, p):
    q = apply(T, p)
    np.testing.assert_allclose(
        np.linalg.norm(q[:, None] - q[None], axis=-1),
        np.linalg.norm(p[:, None] - p[None], axis=-1),
        atol=1e-12,
    )


@given(st.data())
def test_apply_broadcasts_a_batch_of_transforms_over_their_points(data):
    T = data.draw(transforms((3,)))
    p = data.draw(points(5))
    batched = apply(T, np.broadcast_to(p, (3, 5, 3)))
    for i in range(3):
        np.testing.assert_allclose(batched[i], apply(T[i], p), atol=1e-12)


@given(transforms())
def test_pose7_round_trips_with_a_non_negative_scalar_part(T):
    pose = matrix_to_pose7(T)
    assert pose.shape == (*T.shape[:-2], 7)
    assert np.all(pose[..., 6] >= 0)
    np.testing.assert_allclose(pose7_to_matrix(pose), T, atol=1e-12)


@given(transforms())
def test_rot6d_round_trips(T):
    R = T[..., :3, :3]
    np.testing.assert_allclose(rot6d_to_matrix(matrix_to_rot6d(R)), R, atol=1e-12)


@given(transforms(()), st.floats(0.1, 10.0), st.floats(-0.5, 0.5))
def test_rot6d_to_matrix_makes_a_rotation_of_any_two_non_parallel_rows(T, scale, shear):
    d6 = matrix_to_rot6d(T[:3, :3]).copy()
    d6[:3] *= scale
    d6[3:] += shear * d6[:3]
    R = rot6d_to_matrix(d6)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) > 0
    np.testing.assert_allclose(R[0], T[0, :3], atol=1e-9)  # the first row's direction is kept


@given(transforms(), points())
def test_rotating_a_direction_is_applying_less_the_translation_and_keeps_its_length(T, v):
    v = np.broadcast_to(v, (*T.shape[:-2], *v.shape))
    turned = rotate(T, v)
    np.testing.assert_allclose(turned, apply(T, v) - T[..., None, :3, 3], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(turned, axis=-1), np.linalg.norm(v, axis=-1), atol=1e-12)
