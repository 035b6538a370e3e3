"""The regenerate flow (what the deployments run): incremental when a recorded episode is added."""

from __future__ import annotations

import dataclasses

from flows.models import RegenerateParams
from flows.regenerate import regenerate
from storage import materialise
from tests.flows.support import PLACEMENTS, toy_sources, toy_spec
from tests.generation.synthetic import synthetic_episode


def test_a_new_recording_computes_only_its_own_branches(tmp_path, prefect_api):
    recorded = str(tmp_path / "recorded")
    toy_sources(recorded)
    params = RegenerateParams(
        template=toy_spec(tmp_path / "template.yaml", "replaced"),
        recorded=recorded,
        out=str(tmp_path / "out"),
        results=tmp_path / "results",
    )
    first = regenerate(params)
    assert first.branches == 2 * len(PLACEMENTS) and first.cached_branches == 0
    ep = synthetic_episode(seed=2)
    materialise(recorded, [dataclasses.replace(ep, meta=ep.meta.model_copy(update={"episode_id": "toy-2"}))])
    second = regenerate(params)
    assert second.branches == 3 * len(PLACEMENTS)
    assert second.cached_branches == 2 * len(PLACEMENTS)
    assert second.written == len(PLACEMENTS) * 9 and second.unchanged == first.episodes
