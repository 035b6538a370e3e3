"""VAO keeps exactly what the camera sees at each generated frame; zbuffer drops hidden points."""

from __future__ import annotations

import numpy as np
import pytest

from schemas import Intrinsics
from tests.generation.synthetic import INTRINSICS, T_EE_CAM, annotated, synthetic_spec
from umigen.generation.synthesize import generate_variants
from umigen.generation.vao import visible_points
from umigen.generation.variants import expand_variants
from umigen.geometry import farthest_point_indices, invert, pose7_to_matrix, visible_mask

VAO = {
    "enabled": True,
    "intrinsics": INTRINSICS.model_dump(),
    "camera": {"mount": "wrist", "T_ee_cam": T_EE_CAM.tolist()},
    "depth_range_m": [0.05, 0.5],
}


def generate(spec):
    src, ann = annotated(spec)
    return generate_variants(src, ann, expand_variants(spec), spec)


def in_view_share(ep) -> np.ndarray:
    """Per frame, the share of real points that project inside the image with depth in range."""
    shares = []
    for t in range(ep.length):
        n = ep.point_count[t]
        cam = invert(pose7_to_matrix(ep.cam_pose[t]))
        pts = ep.point_cloud[t, :n, :3] @ cam[:3, :3].T + cam[:3, 3]
        shares.append(visible_mask(pts, INTRINSICS, (0.05, 0.5)).mean())
    return np.array(shares)


def test_every_kept_point_projects_inside_the_image_with_depth_in_range():
    (ep,) = generate(synthetic_spec(vao=VAO, placements=[{"cube": [0.05, 0.02, 0.0, 0.3]}]))
    assert ep.meta.lineage.vao
    assert np.all(in_view_share(ep) == 1.0)
    assert ep.point_cloud.shape[1] == 256 and np.all(ep.point_count <= 256)


def test_without_vao_some_points_lie_outside_the_view():
    (ep,) = generate(synthetic_spec(placements=[{"cube": [0.05, 0.02, 0.0, 0.3]}]))
    assert not ep.meta.lineage.vao
    assert in_view_share(ep).min() < 0.9


def test_the_camera_frame_cloud_is_the_base_cloud_seen_from_cam_pose():
    (ep,) = generate(synthetic_spec(vao=VAO))
    t, n = 12, ep.point_count[12]
    T_base_cam = pose7_to_matrix(ep.cam_pose[t])
    back = ep.point_cloud_cam[t, :n, :3] @ T_base_cam[:3, :3].T + T_base_cam[:3, 3]
    np.testing.assert_allclose(back, ep.point_cloud[t, :n, :3], atol=1e-4)


def test_fewer_visible_points_than_asked_are_padded_and_counted():
    (ep,) = generate(synthetic_spec(vao=VAO, points=2048))
    assert np.all(ep.point_count < 2048)
    t = int(np.argmin(ep.point_count))
    assert np.all(ep.point_cloud[t, ep.point_count[t] :] == 0.0)


def test_the_ordered_sampler_keeps_as_many_points_of_the_view_as_exact_fps():
    placements = [{"cube": [0.05, 0.02, 0.0, 0.3]}, {"cube": [-0.03, 0.04, 0.0, 0.0]}]
    exact = generate(synthetic_spec(vao=VAO, placements=placements))
    ordered = generate(synthetic_spec(vao=VAO | {"sampler": "ordered"}, placements=placements))
    for e, o in zip(exact, ordered, strict=True):
        assert np.all(in_view_share(o) == 1.0)
        np.testing.assert_array_equal(o.point_count, e.point_count)
        assert not np.array_equal(o.point_cloud, e.point_cloud)  # another sample of the same view


def test_with_nothing_moved_and_everything_in_view_the_ordered_sampler_is_exact_fps():
    wide = Intrinsics(width=2000, height=2000, fx=10.0, fy=10.0, cx=1000.0, cy=1000.0)
    vao = VAO | {"intrinsics": wide.model_dump(), "depth_range_m": [0.01, 10.0]}
    still = [{"cube": [0.0, 0.0, 0.0, 0.0], "bin": [0.0, 0.0, 0.0, 0.0]}]
    (exact,) = generate(synthetic_spec(vao=vao, placements=still))
    (ordered,) = generate(synthetic_spec(vao=vao | {"sampler": "ordered"}, placements=still))
    src, _ = annotated(synthetic_spec(vao=vao, placements=still))
    assert np.all(exact.point_count == np.minimum(256, src.episode.point_count))  # all in view
    np.testing.assert_array_equal(ordered.point_cloud, exact.point_cloud)


def test_zbuffer_removes_points_behind_a_nearer_surface():
    cam = Intrinsics(width=100, height=100, fx=100.0, fy=100.0, cx=49.5, cy=49.5)
    g = np.linspace(-0.2, 0.2, 60)
    far = np.stack(np.meshgrid(g, g, [1.0]), -1).reshape(-1, 3)
    h = np.linspace(-0.05, 0.05, 30)
    near = np.stack(np.meshgrid(h, h, [0.5]), -1).reshape(-1, 3)
    pts = np.concatenate([near, far])
    kept = visible_points(pts, cam, (0.1, 2.0), "zbuffer", margin_m=0.01)
    is_far = kept >= len(near)
    assert np.all(np.isin(np.arange(len(near)), kept)), "the near surface stays"
    behind = np.all(np.abs(far[:, :2] / 1.0) < 0.05 / 0.5 * 0.9, axis=1)
    kept_far = kept[is_far] - len(near)
    assert not np.any(behind[kept_far]), "far points hidden by the near plane are dropped"
    clear = np.any(np.abs(far[:, :2]) > 0.15, axis=1)
    assert np.all(np.isin(np.flatnonzero(clear), kept_far)), "far points clear of the near plane stay"
    assert len(visible_points(pts, cam, (0.1, 2.0), "none")) == len(pts)


def test_fused_fill_adds_points_the_source_frame_did_not_see():
    plain = generate(synthetic_spec(vao=VAO | {"occlusion": "zbuffer"}, points=2048))[0]
    filled = generate(synthetic_spec(vao=VAO | {"occlusion": "zbuffer", "fill": "fused"}, points=2048))[0]
    assert filled.point_count.sum() > 1.2 * plain.point_count.sum()
    assert np.all(in_view_share(filled) == 1.0)


WRIST = Intrinsics(width=640, height=480, fx=600.0, fy=600.0, cx=319.5, cy=239.5)


def sampled_plane(half_m: float, n: int, depth_m: float, tilt: float = 0.0) -> np.ndarray:
    """(n, 3) camera-frame points of a square plane of half-width ``half_m`` at ``depth_m``, its depth
    rising by ``tilt`` per metre of y, sampled as the ingest samples a frame (a dense grid, then FPS)."""
    g = np.linspace(-half_m, half_m, 200)
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    pts = np.c_[grid, depth_m + tilt * grid[:, 1]]
    return pts[farthest_point_indices(pts, n)]


@pytest.mark.parametrize("face_points", [300, 1000, 5000])
def test_zbuffer_a_sampled_face_hides_what_lies_behind_it_at_any_point_count(face_points):
    face = sampled_plane(0.05, face_points, 0.4)  # 10 × 10 cm at 0.4 m
    back = sampled_plane(0.15, 4000, 0.6)
    kept = visible_points(np.concatenate([face, back]), WRIST, (0.1, 2.0), "zbuffer")
    behind = np.all(np.abs(back[:, :2] * 0.4 / 0.6) < 0.05, axis=1)
    kept_behind = np.isin(face_points + np.flatnonzero(behind), kept).mean()
    assert kept_behind < 0.05
    assert np.isin(np.arange(face_points), kept).all(), "the face itself stays"
    clear = np.any(np.abs(back[:, :2] * 0.4 / 0.6) > 0.065, axis=1)
    assert np.isin(face_points + np.flatnonzero(clear), kept).all(), "what the face does not cover stays"


@pytest.mark.parametrize("tilt", [0.0, 1.0, 2.0, 4.0])
def test_zbuffer_a_slanted_surface_does_not_hide_itself(tilt):
    plane = sampled_plane(0.15, 3000, 0.5, tilt)
    in_view = visible_mask(plane, WRIST, (0.1, 2.0))
    kept = visible_points(plane, WRIST, (0.1, 2.0), "zbuffer")
    assert len(kept) >= 0.99 * in_view.sum()
