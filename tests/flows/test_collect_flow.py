"""The collect and pipeline flows: sessions → one commit, the collection event, cached re-runs."""

from __future__ import annotations

import time

import pytest

from flows.collect import collect
from flows.events import SESSION_COLLECTED
from flows.models import CollectParams, PipelineParams
from flows.pipeline import pipeline
from storage import list_versions, read_episodes
from tasks.example import example_spec
from tasks.specs import write_spec
from tests.flows.support import example_sessions, task_states


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    return example_sessions(tmp_path_factory.mktemp("sessions"))


def collected_events(episode_id: str, dataset: str, timeout_s: float = 20.0) -> list:
    """The collection events about ``episode_id`` written to ``dataset`` (other tests share the API)."""
    from prefect.client.orchestration import get_client
    from prefect.events.filters import EventFilter, EventNameFilter, EventResourceFilter

    flt = EventFilter(
        event=EventNameFilter(name=[SESSION_COLLECTED]),
        resource=EventResourceFilter(id=[f"umigen.session.{episode_id}"]),
    )
    deadline = time.monotonic() + timeout_s
    with get_client(sync_client=True) as client:
        while True:
            events = [
                e
                for e in client.read_events(filter=flt, limit=50).events
                if e.payload.get("dataset") == dataset
            ]
            if events or time.monotonic() > deadline:
                return events
            time.sleep(0.3)


def test_collect_commits_the_episode_emits_the_event_and_reruns_cached(sessions, prefect_api, tmp_path):
    out = str(tmp_path / "ds")
    params = CollectParams(sessions=sessions, out=out, points=512, results=tmp_path / "results")
    r = collect(params)
    eid = "umigen-example-seed0-demo0"
    assert r.episode_ids == [eid] and r.written == 1 and r.version == 1 and r.tag.startswith(eid)
    assert read_episodes(out)[0].num_points == 512
    events = collected_events(eid, out)
    assert len(events) == 1 and events[0].payload == {
        "session": str(sessions[0]),
        "episode_id": eid,
        "dataset": out,
        "version": 1,
    }
    again = collect(params)
    assert set(task_states(again.flow_run_id, 2).values()) == {"Cached"}
    assert [v.version for v in list_versions(out)] == [1]


def test_pipeline_with_given_sessions_records_then_generates(sessions, prefect_api, tmp_path):
    template = write_spec(example_spec(sessions[0], "unused", "unused"), tmp_path / "template.yaml")
    params = PipelineParams(
        sessions=sessions, spec=template, work_dir=tmp_path / "work", results=tmp_path / "results"
    )
    r = pipeline(params)
    assert r.collected.version == r.generated.version == 1
    assert r.generated.episodes == r.generated.written == 8 * 9 and r.generated.branches == 8
    assert r.collected.dataset == str(tmp_path / "work" / "recorded")
    assert r.generated.dataset == str(tmp_path / "work")
    assert [(v.lineage["flow"], v.tags) for v in list_versions(r.collected.dataset)] == [
        ("collect", (r.collected.tag,))
    ]
    assert [(v.lineage["flow"], v.tags) for v in list_versions(r.generated.dataset)] == [
        ("generate", (r.generated.tag,))
    ]
