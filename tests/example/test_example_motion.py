"""The example is a physically consistent pick-and-place: the kiwi lies still until the fingers close on
it, travels rigidly with the gripper, rests on the plate after release, and nothing interpenetrates."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from umigen.example import GroundTruth
from umigen.example.rig import FINGER_SIZE_M, OPEN_WIDTH_M
from umigen.example.scene import KIWI_SEMI_AXES_M, PLATE_HEIGHT_M
from umigen.geometry import apply, compose, invert


def _mesh(gt: GroundTruth, name: str) -> np.ndarray:
    i = list(gt.mesh_names).index(name)
    return gt.mesh_vertices[gt.mesh_vertex_offsets[i] : gt.mesh_vertex_offsets[i + 1]]


def _posed(gt: GroundTruth, name: str) -> np.ndarray:
    """Vertices (F, V, 3) of mesh ``name`` in base at every frame."""
    i = list(gt.mesh_names).index(name)
    return apply(gt.mesh_poses[:, i], _mesh(gt, name))


def test_stages_are_ordered_and_cover_the_episode(example_sessions: list[Path]) -> None:
    for session in example_sessions:
        gt = GroundTruth.load(session)
        assert np.all(np.diff(gt.event_times_s) > 0) and np.all(np.diff(gt.event_frames) >= 0)
        assert list(gt.stage_kinds) == ["motion", "skill", "motion", "skill"]
        assert list(gt.stage_objects) == ["", "kiwi", "", "plate"]
        assert np.all(np.diff(gt.stage_until) > 0) and gt.stage_until[-1] == gt.num_frames
        assert gt.stage_until[0] <= gt.event_frame("close_start") < gt.stage_until[1]
        assert gt.stage_until[2] <= gt.event_frame("open_start")


def test_gripper_closes_on_the_kiwi_and_reopens(example_sessions: list[Path]) -> None:
    gt = GroundTruth.load(example_sessions[0])
    w = gt.gripper_width_m
    closed, opened = gt.event_frame("close_end"), gt.event_frame("open_start")
    assert w[0] == w[-1] == OPEN_WIDTH_M
    np.testing.assert_allclose(w[closed:opened], 2 * KIWI_SEMI_AXES_M[1], atol=1e-12)
    assert np.all(w[: gt.event_frame("close_start")] == OPEN_WIDTH_M)


def test_kiwi_rests_then_moves_rigidly_with_the_gripper(example_sessions: list[Path]) -> None:
    for session in example_sessions:
        gt = GroundTruth.load(session)
        kiwi = _posed(gt, "kiwi")
        closed, opened = gt.event_frame("close_end"), gt.event_frame("open_start")
        np.testing.assert_allclose(kiwi[:closed].min(axis=1)[:, 2], 0.0, atol=1e-4)  # lying on the table
        np.testing.assert_allclose(kiwi[opened:].min(axis=1)[:, 2], PLATE_HEIGHT_M, atol=1e-4)  # on the plate
        np.testing.assert_array_equal(gt.T_base_object[:closed], gt.T_base_object[[0] * closed])
        held = compose(invert(gt.T_base_ee[closed:opened]), gt.T_base_object[closed:opened])
        np.testing.assert_allclose(held, held[[0] * len(held)], atol=1e-9)
        plate_xy = gt.T_base_target[:2, 3]
        np.testing.assert_allclose(gt.T_base_object[-1, :2, 3], plate_xy, atol=1e-9)
        assert np.linalg.norm(gt.T_base_object[0, :2, 3] - plate_xy) > 0.15


def test_kiwi_never_sinks_into_table_or_plate(example_sessions: list[Path]) -> None:
    for session in example_sessions:
        gt = GroundTruth.load(session)
        kiwi = _posed(gt, "kiwi")
        assert kiwi[..., 2].min() > -1e-6
        over_plate = np.linalg.norm(kiwi[..., :2] - gt.T_base_target[:2, 3], axis=-1) < 0.06
        assert np.all(kiwi[..., 2][over_plate] > PLATE_HEIGHT_M - 1e-6)


def test_fingers_never_penetrate_table_kiwi_or_plate(example_sessions: list[Path]) -> None:
    half = np.asarray(FINGER_SIZE_M) / 2 - 1e-4
    for session in example_sessions:
        gt = GroundTruth.load(session)
        kiwi, plate = _posed(gt, "kiwi"), _posed(gt, "plate")
        for side in ("finger_left", "finger_right"):
            i = list(gt.mesh_names).index(side)
            assert _posed(gt, side)[..., 2].min() > 0.0
            T_finger_base = invert(gt.mesh_poses[:, i])
            for others in (kiwi, plate):
                local = apply(T_finger_base, others)
                assert not np.any(np.all(np.abs(local) < half, axis=-1))
