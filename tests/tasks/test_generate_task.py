"""annotate and generate bodies (``task.fn``): plans, branches, keys per branch, batching-independence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from schemas.generation import AnnotationSource
from storage import materialise
from tasks.checks import check_spec
from tasks.generate import annotate, generate_branch, inputs_fingerprint, job_of, load_job
from tasks.specs import write_spec
from tests.flows.support import PLACEMENTS, SOURCE_IDS, toy_sources, toy_spec
from tests.generation.synthetic import synthetic_episode
from umigen.generation.job import read_spec, write_annotations


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy")
    toy_sources(str(root / "src"))
    return toy_spec(root / "spec.yaml", str(root / "src"))


def test_annotate_checks_the_job_and_plans_one_branch_per_source_and_placement(spec):
    plan = annotate.fn(spec, inputs_fingerprint(spec))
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
    plan = annotate.fn(spec, inputs_fingerprint(spec))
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
    plan = annotate.fn(spec, inputs_fingerprint(spec))
    branch = plan.branches()[4]  # source 1, placement 1
    alone = generate_branch.fn(branch)
    job = load_job(spec)
    everything = [e for e in job.generate(1) if e.meta.lineage.placement_id == 1]
    assert [e.meta.episode_id for e in alone] == [e.meta.episode_id for e in everything]
    for a, b in zip(alone, everything, strict=True):
        np.testing.assert_array_equal(a.point_cloud, b.point_cloud)
        np.testing.assert_array_equal(a.action, b.action)


def test_a_worker_refuses_a_source_that_changed_since_annotation(spec):
    plan = annotate.fn(spec, inputs_fingerprint(spec))
    stale = plan.branches()[0].model_copy(update={"source_hash": "f" * 64})
    with pytest.raises(RuntimeError, match="changed since it was annotated"):
        job_of(stale)


def test_the_inputs_fingerprint_follows_the_stored_episodes(tmp_path):
    toy_sources(str(tmp_path / "src"))
    spec = toy_spec(tmp_path / "spec.yaml", str(tmp_path / "src"))
    before = inputs_fingerprint(spec)
    ep = synthetic_episode(seed=7)
    materialise(
        str(tmp_path / "src"),
        [dataclasses.replace(ep, meta=ep.meta.model_copy(update={"episode_id": "toy-1"}))],
    )
    assert inputs_fingerprint(spec) != before


def test_a_relative_source_is_read_from_the_spec_folder_whatever_the_working_folder(
    spec, tmp_path, monkeypatch
):
    relative = write_spec(
        read_spec(spec).model_copy(
            update={"source": read_spec(spec).source.model_copy(update={"uri": "src"})}
        ),
        spec.parent / "relative.yaml",
    )
    monkeypatch.chdir(spec.parent)
    here = inputs_fingerprint(relative)
    monkeypatch.chdir(tmp_path)
    check_spec(relative)  # the command's early check finds it too
    assert inputs_fingerprint(relative) == here


def test_a_spec_copied_elsewhere_is_planned_again_so_its_plan_and_lineage_name_the_copy(spec, tmp_path):
    copy = tmp_path / "copy.yaml"
    copy.write_bytes(spec.read_bytes())  # its source is an absolute URI: the same job
    assert inputs_fingerprint(copy) != inputs_fingerprint(spec)  # so annotate's cache key differs


def test_editing_a_saved_annotation_file_changes_the_keys_of_annotate_and_of_every_branch(spec, tmp_path):
    inline = annotate.fn(spec, inputs_fingerprint(spec))
    saved = write_annotations(tmp_path / "annotations.json", inline.annotations)
    from_file = read_spec(spec).model_copy(
        update={"objects": [], "stages": [], "annotation": AnnotationSource(file=saved.name)}
    )
    spec_path = write_spec(from_file, tmp_path / "from_file.yaml")
    before = inputs_fingerprint(spec_path)
    plan = annotate.fn(spec_path, before)
    first = plan.annotations[0]
    moved = first.stages[0].model_copy(update={"end": first.stages[0].end + 1})
    later = first.stages[1].model_copy(update={"start": moved.end})
    edited = first.model_copy(update={"stages": [moved, later, *first.stages[2:]]})
    write_annotations(saved, [edited, *plan.annotations[1:]])
    assert inputs_fingerprint(spec_path) != before
    replanned = annotate.fn(spec_path, inputs_fingerprint(spec_path))
    keys = [b.cache_fingerprint() for b in plan.branches()]
    new_keys = [b.cache_fingerprint() for b in replanned.branches()]
    n = len(PLACEMENTS)
    assert all(a != b for a, b in zip(keys[:n], new_keys[:n], strict=True))  # source 0: its annotation
    assert keys[n:] == new_keys[n:]  # source 1 keeps its annotation, so its branches keep their keys


def test_an_episode_carries_the_hash_of_what_it_depends_on_not_of_the_whole_spec(spec, tmp_path):
    edited = read_spec(spec).model_copy(
        update={"placements": [PLACEMENTS[0], PLACEMENTS[1], {"cube": [0.0, 0.0, 0.0]}]}
    )
    before, after = load_job(spec), load_job(write_spec(edited, tmp_path / "edited.yaml"), edited)
    ids = {0: "toy-toy-0-p000-q0", 2: "toy-toy-0-p002-q0"}

    def stamped(job):
        return {
            e.meta.episode_id: e.meta.spec_hash for e in job.generate(0) if e.meta.episode_id in ids.values()
        }

    a, b = stamped(before), stamped(after)
    assert a[ids[0]] == b[ids[0]]  # placement 0 untouched: the same bytes whatever was cached
    assert a[ids[2]] != b[ids[2]]  # its own placement edited
