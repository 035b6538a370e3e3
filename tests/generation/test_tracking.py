"""A blended motion keeps the source's path and pace, and absolute targets are commanded so that a
controller lagging as the source's did follows the generated path."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.generation.synthetic import annotated, synthetic_episode, synthetic_spec
from umigen.generation.plan import progress
from umigen.generation.sources import EXACT, Tracking, source_episode
from umigen.generation.synthesize import generate_variants
from umigen.generation.variants import expand_variants
from umigen.geometry import matrix_to_rot6d, pose7_to_matrix, rot_z

PLACEMENT = [{"cube": [0.05, -0.03, 0.0], "bin": [-0.02, 0.04, 0.0]}]
MOMENTUM, GAIN = 0.6, 0.1


def lagging_controller(targets: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(T, 3) positions of a damped second-order lag driven by absolute ``targets`` (T, 3) from
    ``start``: ``v(t) = MOMENTUM v(t-1) + GAIN (c(t) - p(t))``, ``p(t+1) = p(t) + v(t)``."""
    p, v = [start], np.zeros(3)
    for c in targets[:-1]:
        v = MOMENTUM * v + GAIN * (c - p[-1])
        p.append(p[-1] + v)
    return np.array(p)


def lagging_episode():
    """The toy episode as a robot with a lagging controller recorded it: the toy's positions are what
    the controller reached, its targets what made it reach them (inverting the lag)."""
    ep = synthetic_episode()
    p = pose7_to_matrix(ep.ee_pose)[:, :3, 3]
    v = np.diff(p, axis=0)
    previous = np.concatenate([np.zeros((1, 3)), v[:-1]])
    targets = p[:-1] + (v - MOMENTUM * previous) / GAIN
    action = ep.action.copy()
    action[:-1, :3] = targets
    return dataclasses.replace(ep, action=action.astype(np.float32))


def test_the_fitted_tracking_recovers_the_sources_controller():
    src = source_episode(lagging_episode(), synthetic_spec())
    fitted = Tracking.fit(src, (0, 3))
    assert fitted.momentum == pytest.approx(MOMENTUM, abs=0.02)
    assert fitted.gain == pytest.approx(GAIN, abs=0.01)


def test_a_source_that_reaches_its_targets_tracks_exactly():
    assert Tracking.fit(source_episode(synthetic_episode(), synthetic_spec()), (0, 3)) == EXACT


@pytest.mark.parametrize("replan", ["linear", "blend"])
def test_fitted_targets_bring_a_lagging_controller_onto_the_generated_path(replan):
    ep = lagging_episode()
    errors = {}
    for tracking in ("fitted", "none"):
        spec = synthetic_spec(
            replan=replan,
            placements=PLACEMENT,
            action={"position": [0, 3], "rotation6d": [3, 9], "kind": "absolute", "tracking": tracking},
        )
        src, ann = annotated(spec, ep)
        (g,) = generate_variants(src, ann, expand_variants(spec), spec)
        planned = g.ee_pose[:, :3].astype(np.float64)
        reached = lagging_controller(g.action[:, :3].astype(np.float64), planned[0])
        errors[tracking] = np.abs(reached - planned).max()
    assert errors["fitted"] < 1e-3
    assert errors["none"] > 10 * errors["fitted"]


def test_a_blended_motion_keeps_the_sources_pace_and_joins_the_next_skill():
    spec = synthetic_spec(replan="blend", placements=PLACEMENT)
    src, ann = annotated(spec)
    (g,) = generate_variants(src, ann, expand_variants(spec), spec)
    source = src.T_base_ee[:, :3, 3]
    for stage, after in zip(ann.stages[:-1], ann.stages[1:], strict=True):
        if stage.kind != "motion":
            continue
        s, e = stage.start, stage.end
        w = progress(source[max(s - 1, 0)], source[s:e])
        shift = g.ee_pose[s:e, :3] - source[s:e]
        start_shift = g.ee_pose[max(s - 1, 0), :3] - source[max(s - 1, 0)] if s else np.zeros(3)
        goal_shift = g.ee_pose[e, :3] - source[e]  # the next skill's first frame moves rigidly
        expected = (1 - w)[:, None] * start_shift + w[:, None] * goal_shift
        np.testing.assert_allclose(shift, expected, atol=1e-5)
        assert after.kind == "skill"


def test_a_blended_motion_rotates_by_its_progress():
    yawed = [{"cube": [0.05, -0.03, 0.0, 0.6], "bin": [-0.02, 0.04, 0.0, -0.4]}]
    spec = synthetic_spec(replan="blend", placements=yawed)
    src, ann = annotated(spec)
    (g,) = generate_variants(src, ann, expand_variants(spec), spec)
    first = ann.stages[0]
    R = pose7_to_matrix(g.ee_pose)[:, :3, :3]
    R_src = src.T_base_ee[:, :3, :3]
    w = progress(src.T_base_ee[0, :3, 3], src.T_base_ee[first.start : first.end, :3, 3])
    for t, frac in zip(range(first.start, first.end), w, strict=True):
        expected = rot_z(0.6 * frac)[:3, :3] @ R_src[t]
        np.testing.assert_allclose(matrix_to_rot6d(R[t]), matrix_to_rot6d(expected), atol=1e-5)
