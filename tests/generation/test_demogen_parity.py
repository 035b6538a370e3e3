"""With VAO off, UMIGen reproduces DemoGen's own generator on DemoGen's real source demos."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tests.generation.demogen_reference import DATA, demogen_spec, reference
from umigen.generation import load_job

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason="DemoGen reference data not present")


def symmetric_mean_nn(a: np.ndarray, b: np.ndarray) -> float:
    d_ab, _ = cKDTree(b).query(a)
    d_ba, _ = cKDTree(a).query(b)
    return float(max(d_ab.mean(), d_ba.mean()))


@pytest.fixture(
    scope="module", params=[(t, s) for t in ("flower", "mug") for s in ("linear", "stepwise")], ids=str
)
def generated(request):
    task, style = request.param
    job = load_job(DATA / f"{task}_spec.json", demogen_spec(task, style))
    episodes = [e for i in range(len(job.sources)) for e in job.generate(i)]
    return task, episodes


def test_agent_pos_matches_demogen_within_1mm_at_every_frame(generated):
    task, episodes = generated
    _, out = reference(task)
    assert [e.length for e in episodes] == np.diff(out["all_episode_ends"], prepend=0).tolist()
    ours = np.concatenate([e.agent_pos for e in episodes])
    assert np.abs(ours - out["all_agent_pos"]).max() < 1e-3


def test_actions_match_demogen(generated):
    task, episodes = generated
    _, out = reference(task)
    assert np.abs(np.concatenate([e.action for e in episodes]) - out["all_action"]).max() < 1e-3


def test_point_clouds_match_demogen_within_1mm_mean_nearest_neighbour(generated):
    task, episodes = generated
    _, out = reference(task)
    n = len(out["episode_ends"])
    ours = np.concatenate([e.point_cloud for e in episodes[:n]])
    theirs = out["point_cloud"]
    assert ours.shape == theirs.shape
    worst = max(symmetric_mean_nn(a[:, :3], b[:, :3]) for a, b in zip(ours, theirs, strict=True))
    assert worst < 1e-3


def test_generated_episodes_carry_their_lineage(generated):
    _, episodes = generated
    first = episodes[0].meta
    assert first.lineage.generated and not first.lineage.vao
    assert first.lineage.source_episode_id.endswith("-0") and first.lineage.placement_id == 0
    assert len({e.meta.episode_id for e in episodes}) == len(episodes)
