"""Replanned motion: DemoGen's stepwise as DemoGen plans it, a stepwise plan that reaches its goal, the
start of an absolute-action demo, and the step limit that refuses jumps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from schemas import InputError
from tests.generation.synthetic import GRASP, synthetic_episode, synthetic_spec
from umigen.generation.annotate import annotation_from_spec
from umigen.generation.job import load_job
from umigen.generation.plan import Z_STEP_M, reaching_steps, source_steps, stepwise_steps
from umigen.generation.sources import source_episode
from umigen.generation.synthesize import generate_variants
from umigen.generation.variants import expand_variants
from umigen.geometry import pose7_to_matrix

offsets = st.floats(-0.2, 0.2, allow_nan=False)


def test_stepwise_is_demogens_plan_and_drops_the_vertical_remainder():
    d = np.array([0.1, 0.0, -0.071])  # 4 z steps of 15 mm fit (11 mm left over), 5 frames given
    steps = stepwise_steps(d, 5, xy_first=False)
    np.testing.assert_array_equal(steps[:4], [[0.0, 0.0, -Z_STEP_M]] * 4)  # not -0.026 on the 4th
    np.testing.assert_array_equal(steps[4], [0.1, 0.0, 0.0])


def test_stepwise_drops_the_xy_move_when_its_z_steps_fill_the_stage():
    steps = stepwise_steps(np.array([0.1, 0.0, 0.075]), 5, xy_first=True)
    np.testing.assert_array_equal(steps, [[0.0, 0.0, Z_STEP_M]] * 5)


def test_stepwise_moves_nothing_vertically_below_one_step():
    steps = stepwise_steps(np.array([0.06, 0.0, 0.012]), 3, xy_first=True)
    np.testing.assert_array_equal(steps, [[0.02, 0.0, 0.0]] * 3)


@given(st.tuples(offsets, offsets, offsets), st.integers(1, 40), st.booleans())
def test_a_reaching_stepwise_plan_ends_at_its_displacement(d, n, xy_first):
    steps = reaching_steps(np.array(d), n, xy_first)
    assert steps.shape == (n, 3)
    np.testing.assert_allclose(steps.sum(axis=0), d, atol=1e-12)


@given(st.tuples(offsets, offsets, offsets), st.integers(1, 40), st.booleans())
def test_given_the_frames_a_reaching_plan_moves_at_most_15mm_vertically_and_never_diagonally(d, n, xy_first):
    needed = math.ceil(abs(d[2]) / Z_STEP_M - 1e-9) + (math.hypot(d[0], d[1]) > 1e-9)
    steps = reaching_steps(np.array(d), n, xy_first)
    if n >= needed:
        assert np.all(np.abs(steps[:, 2]) <= Z_STEP_M + 1e-12)
        diagonal = (np.abs(steps[:, 2]) > 1e-9) & (np.hypot(steps[:, 0], steps[:, 1]) > 1e-9)
        assert not diagonal.any()


def test_a_reaching_plan_moves_xy_first_on_the_first_motion_and_z_first_after():
    d = np.array([0.1, 0.0, 0.06])
    first, later = reaching_steps(d, 5, xy_first=True), reaching_steps(d, 5, xy_first=False)
    np.testing.assert_allclose(first, [[0.1, 0, 0]] + [[0, 0, 0.015]] * 4)
    np.testing.assert_allclose(later, [[0, 0, 0.015]] * 4 + [[0.1, 0, 0]])


def _generate(**overrides):
    ep = synthetic_episode()
    spec = synthetic_spec(**overrides)
    src = source_episode(ep, spec)
    ann = annotation_from_spec(spec, 0, 1, src, "<spec>")
    return ep, generate_variants(src, ann, expand_variants(spec), spec)


@pytest.mark.parametrize("replan", ["linear", "stepwise", "stepwise-reach", "blend"])
def test_an_absolute_action_demo_starts_at_the_source_start_pose(replan):
    ep, generated = _generate(replan=replan, placements=[{"cube": [0.05, -0.03, 0.0, 0.6]}])
    start = pose7_to_matrix(ep.ee_pose[0])
    for g in generated:
        np.testing.assert_allclose(pose7_to_matrix(g.ee_pose[0]), start, atol=1e-6)
        np.testing.assert_allclose(g.agent_pos[0], ep.agent_pos[0], atol=1e-6)


def test_a_source_starts_from_the_pose_before_its_first_delta_action_or_else_at_its_first_frame():
    ep = synthetic_episode()
    absolute = source_episode(ep, synthetic_spec())
    np.testing.assert_array_equal(absolute.T_start, absolute.T_base_ee[0])
    delta = source_episode(ep, synthetic_spec(action={"position": [0, 3], "kind": "delta"}))
    assert delta.T_pre is not None
    np.testing.assert_array_equal(delta.T_start, delta.T_pre)
    np.testing.assert_allclose(delta.T_start[:3, 3], ep.agent_pos[0, :3] - ep.action[0, :3], atol=1e-6)


def test_an_absolute_action_demo_reaches_the_moved_grasp_approach_at_the_end_of_its_first_motion():
    ep, (g,) = _generate(placements=[{"cube": [0.05, -0.03, 0.0]}])
    np.testing.assert_allclose(g.ee_pose[3, :3], ep.ee_pose[3, :3] + [0.05, -0.03, 0.0], atol=1e-6)
    step = np.linalg.norm(np.diff(g.ee_pose[:4, :3], axis=0), axis=1)
    np.testing.assert_allclose(step, step[0], rtol=1e-5)  # linear: 3 equal steps from the start


CARRY_TO_ABOVE_THE_BIN = [  # the source's diagonal carry is part of the cube's skill
    {"kind": "motion", "until": 4},
    {"kind": "skill", "object": "cube", "until": 22, "grasp": GRASP},
    {"kind": "motion", "until": 24},
    {"kind": "skill", "object": "bin"},
]


def _spec_file(tmp_path, source_uri: str, **overrides):
    import yaml

    overrides = {"stages": CARRY_TO_ABOVE_THE_BIN, **overrides}
    spec = synthetic_spec(source={"uri": source_uri, "format": "lance"}, **overrides)
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_defaults=True)))
    return path


@pytest.fixture(scope="module")
def toy_source(tmp_path_factory):
    from storage import materialise

    uri = str(tmp_path_factory.mktemp("src"))
    materialise(uri, [synthetic_episode()])
    return uri


def load(path):
    from storage import read_episodes

    return load_job(path, read_episodes=read_episodes)


def test_a_reaching_plan_that_must_jump_is_refused_with_the_step_it_needs(tmp_path, toy_source):
    largest = source_steps(source_episode(synthetic_episode(), synthetic_spec())).max()
    # from the start, 3 frames to go down 45 mm and across: 2 × 22.5 mm down, then across in one
    far = [{"cube": [0.0, 0.0, 0.0], "bin": [0.0, 0.0, 0.0]}, {"cube": [0.09, 0.0, 0.0], "bin": [0.09, 0, 0]}]
    path = _spec_file(tmp_path, toy_source, replan="stepwise-reach", placements=far)
    with pytest.raises(InputError) as err:
        load(path)
    line = str(err.value)
    assert line.startswith(
        f"{path}: placements.1: episode toy, perturbation 0: stage 0 (motion) moves the end-effector "
        "90.0 mm into frame 1, "
    )
    assert f"more than the {largest * 1000:.1f} mm allowed (the source's largest step)" in line


def test_a_reaching_plan_within_the_source_steps_is_generated(tmp_path, toy_source):
    near = [{"cube": [0.03, -0.02, 0.0], "bin": [0.03, -0.02, 0.0]}]
    job = load(_spec_file(tmp_path, toy_source, replan="stepwise-reach", placements=near))
    (g,) = job.generate(0)
    steps = np.linalg.norm(np.diff(g.ee_pose[:, :3], axis=0), axis=1)
    assert steps.max() <= source_steps(job.sources[0]).max() + 1e-6


def test_a_stated_step_limit_holds_for_any_plan(tmp_path, toy_source):
    path = _spec_file(tmp_path, toy_source, replan="linear", max_step_m=0.01)
    with pytest.raises(InputError, match=r"placements.0: .* more than the 10.0 mm allowed \(max_step_m\)"):
        load(path)
