"""ingest, materialise, the example spec, and the optional policy / sim tasks (``task.fn``)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from schemas.errors import InputError
from storage import restore_version
from storage.write import content_hash
from tasks.example import example_spec
from tasks.generate import load_job
from tasks.ingest import IngestOptions, ingest_session
from tasks.materialise import commit_episodes, dataset_holds, materialise_episodes
from tasks.optional import UnavailableError
from tasks.policy import evaluate_policy, train_config
from tasks.sim import collect_expert
from tasks.specs import write_spec
from tests.flows.support import example_sessions
from umigen.calibration import calibrate_session
from umigen.io.session_folder import read_session

OPTIONS = IngestOptions(points=512)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    return example_sessions(tmp_path_factory.mktemp("sessions"))[0]


def test_ingest_is_read_session_then_calibrate_session(session):
    ep = ingest_session.fn(session, None, OPTIONS)
    direct = calibrate_session(read_session(session), None, OPTIONS)
    assert content_hash(ep) == content_hash(direct)
    assert ep.meta.episode_id == "umigen-example-seed0-demo0" and ep.num_points == 512


def test_ingest_of_a_broken_session_names_the_file_and_field(session, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in session.iterdir():
        if f.is_file():  # no depth/ folder
            (broken / f.name).write_bytes(f.read_bytes())
    with pytest.raises(InputError, match=r"broken/depth/000000\.png: depth: image missing"):
        ingest_session.fn(broken, None, OPTIONS)


def test_materialise_writes_once_and_knows_when_the_dataset_lost_it(session, tmp_path):
    ep = ingest_session.fn(session, None, OPTIONS)
    uri = str(tmp_path / "ds")
    first = materialise_episodes.fn(uri, [ep], tag="a")
    assert first.episodes_written == 1 and dataset_holds({"uri": uri, "episodes": [ep]})
    moved = dataclasses.replace(ep, meta=ep.meta.model_copy(update={"episode_id": "b"}))
    materialise_episodes.fn(uri, [moved])
    restore_version(uri, first.frames_version)
    assert dataset_holds({"uri": uri, "episodes": [ep]})
    assert not dataset_holds({"uri": uri, "episodes": [moved]})


def test_a_commit_hashes_each_episode_once_for_its_key_and_its_write(
    session, tmp_path, monkeypatch, prefect_api
):
    import storage.write
    import tasks.caching

    episodes = [ingest_session.fn(session, None, OPTIONS)]
    episodes.append(
        dataclasses.replace(episodes[0], meta=episodes[0].meta.model_copy(update={"episode_id": "b"}))
    )
    calls = []

    def counted(episode):
        calls.append(episode.meta.episode_id)
        return content_hash(episode)

    monkeypatch.setattr(tasks.caching, "content_hash", counted)
    monkeypatch.setattr(storage.write, "content_hash", counted)
    written = commit_episodes(tmp_path / "results", str(tmp_path / "ds"), episodes, tag="once").result
    assert written.episodes_written == 2 and sorted(calls) == sorted(e.meta.episode_id for e in episodes)


def test_cache_clean_removes_every_result_and_the_next_commit_runs_again(session, tmp_path, prefect_api):
    from tasks.caching import clean

    episodes = [ingest_session.fn(session, None, OPTIONS)]
    results, uri = tmp_path / "results", str(tmp_path / "ds")
    assert not commit_episodes(results, uri, episodes, tag="c").cached
    assert commit_episodes(results, uri, episodes, tag="c").cached
    done = clean(results)
    assert done.results >= 1 and done.keys >= 1 and done.bytes > 0
    assert not (results / "results").exists() and not (results / "keys").exists()
    again = commit_episodes(results, uri, episodes, tag="c")
    assert not again.cached and again.result.episodes_written == 0  # ran again; the dataset held them


def test_the_example_spec_fits_its_session_and_follows_the_kiwi_protocol(session, tmp_path):
    ep = ingest_session.fn(session, None, OPTIONS)
    uri = str(tmp_path / "ds")
    materialise_episodes.fn(uri, [ep])
    spec = example_spec(session, uri, ep.meta.episode_id)
    assert len(spec.placements) == 8 and spec.perturbations.count == 9
    assert spec.rest == "static" and spec.vao.enabled and spec.vao.camera.mount == "wrist"
    job = load_job(write_spec(spec, tmp_path / "spec.yaml"))
    assert job.num_episodes == 72
    out = job.generate(0, job.variants[:1])[0]
    assert out.meta.lineage.vao and out.point_cloud.shape[1:] == (1024, 6)
    assert np.all(out.point_count > 100)


def test_missing_optional_parts_raise_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "umigen.sim", None)
    with pytest.raises(
        UnavailableError, match=r"umigen\.sim\.collect_expert_episodes is unavailable.*'sim' extra"
    ):
        collect_expert.fn("lift", "Panda", 1)
    monkeypatch.setitem(sys.modules, "umigen.policy", None)
    with pytest.raises(UnavailableError, match=r"umigen\.policy\.make_config .*'policy' extra"):
        train_config("ds", Path("unused"), "dp3")
    with pytest.raises(UnavailableError, match=r"umigen\.policy\.evaluate"):
        evaluate_policy.fn(None, ["lift"], ["Panda"], 1)


SIM_PROGRESS = """
import json
from tasks.progress import listening
from tasks.sim import collect_expert
seen = []
with listening(lambda step, done, total: seen.append([step, done, total])):
    collect_expert.fn("Lift", "Panda", 1, points=128)
print(json.dumps(seen))
"""


def test_sim_collect_reports_its_progress_after_each_attempt():
    """In a fresh interpreter: a process holds one rendering environment."""
    import json
    import subprocess

    from tests.flows.support import ROOT

    r = subprocess.run(
        [sys.executable, "-c", SIM_PROGRESS], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stderr[-3000:]
    seen = json.loads(r.stdout.strip().splitlines()[-1])
    assert seen and seen[-1] == ["sim collect Lift/Panda", 1, 1]
    assert all(total == 1 and done in (0, 1) for _, done, total in seen)
