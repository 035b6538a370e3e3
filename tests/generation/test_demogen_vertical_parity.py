"""Parity with DemoGen where its two replanning styles differ: a short motion stage that moves far down.

The reference is DemoGen's own generator run on flower with its second motion stage on the descent to
the vase (5 frames, 60-75 mm down: 4 or 5 of its 15 mm steps), 48 demos per style
(``tests/fixtures/demogen/make_flower_vertical.py`` regenerates it with DemoGen's code). DemoGen's states
keep the source's vertical profile whatever its z actions do; UMIGen's states follow the plan, so the
states are compared in xy and their z checked against the actions they integrate.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.generation.demogen_reference import DATA, STAGE_ORDER, spec_for
from umigen.generation import load_job

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "demogen" / "flower_vertical.npz"

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason="DemoGen reference data not present")


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(FIXTURE) as ref:
        return {k: ref[k] for k in ref.files}


@pytest.fixture(scope="module", params=["linear", "stepwise"])
def generated(request, reference):
    style = request.param
    frames = dict(zip(STAGE_ORDER, reference["parsing_frames"].tolist(), strict=True))
    per_source = int(np.sum(reference["source_episode"] == 0))
    spec = spec_for(
        "flower",
        style,
        frames,
        reference["object_trans"][:per_source],
        reference["target_trans"][:per_source],
    )
    job = load_job(DATA / "flower_spec.json", spec)
    episodes = [e for i in range(len(job.sources)) for e in job.generate(i)]
    return style, frames, episodes


def test_the_reference_exercises_steps_that_do_not_reach_the_goal(reference):
    """DemoGen's stepwise plan drops the xy move of a stage its 15 mm z-steps fill (so the two styles'
    actions differ), and it does so in some of the reference's episodes."""
    m2, s2 = reference["parsing_frames"][2:]
    starts = np.concatenate([[0], reference["episode_ends"][:-1]])
    stepwise = np.stack([reference["stepwise_action"][a + m2 : a + s2, :3] for a in starts])
    all_vertical = np.all(stepwise[:, :, :2] == 0, axis=(1, 2)) & np.all(stepwise[:, :, 2] != 0, axis=1)
    assert all_vertical.any() and not all_vertical.all()
    assert np.abs(reference["linear_action"] - reference["stepwise_action"]).max() > 0.01


def test_actions_are_demogens_to_float_rounding(generated, reference):
    style, _, episodes = generated
    assert [e.length for e in episodes] == np.diff(reference["episode_ends"], prepend=0).tolist()
    ours = np.concatenate([e.action for e in episodes])
    np.testing.assert_allclose(ours, reference[f"{style}_action"], rtol=0, atol=1e-8)


def test_states_are_demogens_in_xy_and_integrate_their_actions_in_z(generated, reference):
    style, frames, episodes = generated
    ours = np.concatenate([e.agent_pos for e in episodes])
    theirs = reference[f"{style}_agent_pos"]
    np.testing.assert_allclose(ours[:, :2], theirs[:, :2], rtol=0, atol=1e-7)
    np.testing.assert_array_equal(ours[:, 3:], theirs[:, 3:])
    m2, s2 = frames["motion-2"], frames["skill-2"]
    for ep in episodes:
        z, dz = ep.agent_pos[m2 - 1 : s2, 2].astype(np.float64), ep.action[m2:s2, 2]
        np.testing.assert_allclose(np.diff(z), dz, rtol=0, atol=1e-6)
