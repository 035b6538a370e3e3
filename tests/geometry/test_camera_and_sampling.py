"""Projection undoes deprojection, and farthest-point sampling covers its cloud as exact FPS does."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas import Intrinsics
from umigen.geometry import (
    deproject_depth,
    farthest_point_indices,
    farthest_point_order,
    project_points,
    visible_mask,
)

CAMERA = Intrinsics(width=64, height=48, fx=60.0, fy=58.0, cx=31.7, cy=23.2)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_projecting_a_deprojected_depth_image_gives_back_its_pixels_and_depths(seed):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.2, 3.0, (CAMERA.height, CAMERA.width)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = 0.0  # holes
    points, pixel = deproject_depth(depth, CAMERA)
    uv, z = project_points(points.astype(np.float64), CAMERA)
    np.testing.assert_allclose(uv[:, 0], pixel % CAMERA.width, atol=1e-3)
    np.testing.assert_allclose(uv[:, 1], pixel // CAMERA.width, atol=1e-3)
    np.testing.assert_allclose(z, depth.reshape(-1)[pixel], rtol=1e-6)
    u, v = pixel % CAMERA.width, pixel // CAMERA.width
    interior = (u > 0) & (v > 0)  # pixel centres at 0 sit on the image's edge, where rounding decides
    assert np.all(visible_mask(points[interior], CAMERA, (0.1, 3.5)))


def test_points_behind_the_camera_project_nowhere_and_are_not_visible():
    uv, _ = project_points(np.array([[0.1, 0.0, -1.0], [0.0, 0.0, 0.0]]), CAMERA)
    assert np.isnan(uv).all()
    assert not visible_mask(np.array([[0.1, 0.0, -1.0]]), CAMERA, (0.0, 10.0)).any()


def brute_force_fps(points: np.ndarray, n: int, start: int = 0) -> np.ndarray:
    """Textbook farthest-point sampling from ``points[start]`` (O(n M))."""
    chosen = [start]
    dist = np.linalg.norm(points - points[start], axis=1)
    for _ in range(n - 1):
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return np.array(chosen)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(8, 128))
def test_fps_is_textbook_fps_from_its_first_sample(seed, n):
    points = np.random.default_rng(seed).uniform(-0.5, 0.5, (2000, 3))
    idx = farthest_point_indices(points, n)
    assert len(np.unique(idx)) == n
    np.testing.assert_array_equal(idx, brute_force_fps(points.astype(np.float32), n, start=int(idx[0])))


def test_fps_of_fewer_points_than_asked_returns_them_all_in_order():
    np.testing.assert_array_equal(farthest_point_indices(np.zeros((5, 3)), 8), np.arange(5))


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 1499))  # n < M: at n >= M the sample keeps input order
def test_the_farthest_point_order_holds_every_point_and_begins_with_the_fps_sample(seed, n):
    points = np.random.default_rng(seed).uniform(-0.5, 0.5, (1500, 3))
    order = farthest_point_order(points)
    np.testing.assert_array_equal(np.sort(order), np.arange(1500))
    np.testing.assert_array_equal(order[:n], farthest_point_indices(points, n))


def test_the_visible_mask_agrees_with_the_projected_pixels():
    points = np.random.default_rng(3).uniform([-3, -3, -1], [3, 3, 5], (5000, 3))
    uv, z = project_points(points, CAMERA)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < CAMERA.width) & (uv[:, 1] >= 0) & (uv[:, 1] < CAMERA.height)
    expected = (z > 0) & (z >= 0.1) & (z <= 3.5) & inside
    assert 0 < expected.sum() < len(points)
    np.testing.assert_array_equal(visible_mask(points, CAMERA, (0.1, 3.5)), expected)


def coverage_radius(points: np.ndarray, sample: np.ndarray) -> float:
    """How far the farthest of ``points`` (M, 3) lies from its nearest point of ``sample`` (n, 3)."""
    return float(np.linalg.norm(points[:, None] - sample[None], axis=-1).min(axis=1).max())


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_fps_covers_its_cloud_within_twice_the_best_radius_brute_force_finds(seed, n):
    points = np.random.default_rng(seed).uniform(-0.5, 0.5, (9, 3)).astype(np.float32)
    best = min(coverage_radius(points, points[list(c)]) for c in itertools.combinations(range(9), n))
    fps = coverage_radius(points, points[farthest_point_indices(points, n)])
    assert best <= fps <= 2 * best + 1e-6  # FPS is a 2-approximation of the k-centre problem
