"""annotate and generate bodies (``task.fn``): plans, branches, keys per branch, batching-independence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from storage import materialise
from tasks.generate import annotate, generate_branch, job_of, source_fingerprint
from tests.flows.support import PLACEMENTS, SOURCE_IDS, toy_sources, toy_spec
from tests.generation.synthetic import synthetic_episode
from umigen.generation import load_job


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy")
    toy_sources(str(root / "src"))
    return toy_spec(root / "spec.yaml", str(root / "src"))


def test_annotate_checks_the_job_and_plans_one_branch_per_source_and_placement(spec):
    plan = annotate.fn(spec, source_fingerprint(spec))
    assert plan.source_ids == SOURCE_IDS and plan.perturbations == 9
    assert plan.num_episodes == len(SOURCE_IDS) * len(PLACEMENTS) * 9
    assert [a.episode_id for a in plan.annotations] == SOURCE_IDS
    branches = plan.branches(min_episodes=8)
    assert [(b.source_id, b.placement_ids) for b in branches] == [
        (s, [p]) for s in SOURCE_IDS for p in range(len(PLACEMENTS))
    ]
    grouped = plan.branches(min_episodes=18)  # two placements of 9 per task
    assert [b.placement_ids for b in grouped] == [[0, 1], [2]] * len(SOURCE_IDS)
    assert sum(b.episodes for b in grouped) == plan.num_episodes


def test_a_branch_key_ignores_the_other_placements_sources_and_the_spec_path(spec, tmp_path):
    plan = annotate.fn(spec, source_fingerprint(spec))
    b = plan.branches()[1]
    moved = b.spec.model_copy(
        update={"placements": [PLACEMENTS[0], PLACEMENTS[1], {"cube": [0.0, 0.0, 0.0]}]}
    )
    same = b.model_copy(update={"spec": moved, "spec_path": str(tmp_path / "elsewhere.yaml")})
    assert same.cache_fingerprint() == b.cache_fingerprint()
    more = b.spec.model_copy(
        update={"source": b.spec.source.model_copy(update={"episodes": [*SOURCE_IDS, "x"]})}
    )
    assert b.model_copy(update={"spec": more, "n_sources": 3}).cache_fingerprint() == b.cache_fingerprint()
    own = b.spec.model_copy(update={"placements": [PLACEMENTS[0], {"cube": [0.0, 0.0, 0.0]}, PLACEMENTS[2]]})
    assert b.model_copy(update={"spec": own}).cache_fingerprint() != b.cache_fingerprint()
    assert b.model_copy(update={"source_hash": "0" * 64}).cache_fingerprint() != b.cache_fingerprint()


def test_a_branch_generates_what_the_whole_job_generates_for_it(spec):
    plan = annotate.fn(spec, source_fingerprint(spec))
    branch = plan.branches()[4]  # source 1, placement 1
    alone = generate_branch.fn(branch)
    job = load_job(spec)
    everything = [e for e in job.generate(1) if e.meta.lineage.placement_id == 1]
    assert [e.meta.episode_id for e in alone] == [e.meta.episode_id for e in everything]
    for a, b in zip(alone, everything, strict=True):
        np.testing.assert_array_equal(a.point_cloud, b.point_cloud)
        np.testing.assert_array_equal(a.action, b.action)


def test_a_worker_refuses_a_source_that_changed_since_annotation(spec):
    plan = annotate.fn(spec, source_fingerprint(spec))
    stale = plan.branches()[0].model_copy(update={"source_hash": "f" * 64})
    with pytest.raises(RuntimeError, match="changed since it was annotated"):
        job_of(stale)


def test_the_source_fingerprint_follows_the_stored_episodes(tmp_path):
    toy_sources(str(tmp_path / "src"))
    spec = toy_spec(tmp_path / "spec.yaml", str(tmp_path / "src"))
    before = source_fingerprint(spec)
    ep = synthetic_episode(seed=7)
    materialise(
        str(tmp_path / "src"),
        [dataclasses.replace(ep, meta=ep.meta.model_copy(update={"episode_id": "toy-1"}))],
    )
    assert source_fingerprint(spec) != before
