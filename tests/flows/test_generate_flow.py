"""The generate flow: one commit per run, cached across processes, incremental, crash-safe, concurrent."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import pyarrow.compute as pc
import pytest

from schemas.annotation import AnnotationSet
from storage import (
    diff_versions,
    list_tags,
    list_versions,
    materialise,
    open_frames,
    read_episodes,
    restore_version,
)
from storage.read import open_episodes
from tests.flows.support import (
    PLACEMENTS,
    ROOT,
    SOURCE_IDS,
    child_env,
    generate_code,
    run_python,
    task_states,
    toy_sources,
    toy_spec,
)
from tests.generation.synthetic import LENGTH
from umigen.generation import load_job

PER_SOURCE = len(PLACEMENTS) * 9


@pytest.fixture(scope="module")
def first_run(tmp_path_factory, prefect_api):
    """One generate run in a child process: sources, spec, results folder, dataset, its result."""
    root = tmp_path_factory.mktemp("gen")
    toy_sources(str(root / "src"))
    spec = toy_spec(root / "spec.yaml", str(root / "src"))
    out, results = str(root / "ds"), root / "results"
    r = run_python(generate_code(spec, out, results), prefect_api)
    return {"root": root, "spec": spec, "out": out, "results": results, "result": r}


def test_one_run_is_one_tagged_commit_with_lineage(first_run):
    r, out = first_run["result"], first_run["out"]
    assert r["episodes"] == r["written"] == len(SOURCE_IDS) * PER_SOURCE
    assert r["branches"] == len(SOURCE_IDS) * len(PLACEMENTS) and r["cached_branches"] == 0
    versions = list_versions(out)
    assert [v.version for v in versions] == [r["version"]] == [1]
    lineage = versions[0].lineage
    assert lineage["flow_run_id"] == r["flow_run_id"]
    assert set(json.loads(lineage["source_hashes"])) == set(SOURCE_IDS)
    assert lineage["spec_hash"] and lineage["code_version"].startswith("umigen-")
    assert list_tags(out) == {r["tag"]: 1} and r["tag"].startswith("toy-")
    assert open_frames(out).count_rows() == len(SOURCE_IDS) * PER_SOURCE * LENGTH


def run_artifacts(flow_run_id: str) -> dict:
    """Artifact key → artifact of a flow run."""
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterFlowRunId

    flt = ArtifactFilter(flow_run_id=ArtifactFilterFlowRunId(any_=[flow_run_id]))
    with get_client(sync_client=True) as client:
        return {a.key: a for a in client.read_artifacts(artifact_filter=flt)}


def test_the_run_leaves_progress_table_and_summary_artifacts(first_run):
    r = first_run["result"]
    by_key = run_artifacts(r["flow_run_id"])
    pictures = {"generate-picture-0", "generate-picture-1"}
    assert set(by_key) == {
        "generate-fanout",
        "generated-episodes",
        "generate-summary",
        "annotation-toy",
        *pictures,
    }
    assert all("](data:image/png;base64," in by_key[k].data for k in pictures)
    assert by_key["generate-fanout"].type == "progress" and by_key["generate-fanout"].data == 100.0
    table = by_key["generated-episodes"]
    rows = json.loads(table.data) if isinstance(table.data, str) else table.data
    assert table.type == "table"
    assert len(rows) == r["branches"] and sum(row["episodes"] for row in rows) == r["episodes"]
    assert {"points mean", "points fewest", "VAO fill %"} <= set(rows[0])
    summary = by_key["generate-summary"]
    assert summary.type == "markdown"
    assert f"{first_run['out']}@{r['version']}" in summary.data and r["tag"] in summary.data


def test_the_run_attaches_the_annotation_it_generated_with(first_run):
    artifact = run_artifacts(first_run["result"]["flow_run_id"])["annotation-toy"]
    saved = artifact.data.split("```json\n", 1)[1].split("\n```", 1)[0]
    used = load_job(first_run["spec"], read_episodes=read_episodes).annotations
    assert AnnotationSet.model_validate_json(saved) == AnnotationSet(annotations=used)
    assert artifact.type == "markdown" and "| toy-0 | motion [0, 4), skill cube [4, 16)" in artifact.data


def test_rerun_in_a_new_process_is_all_cached_and_changes_no_row(first_run, prefect_api):
    out = first_run["out"]
    before = open_frames(out).to_table(columns=["episode_id", "frame"]).sort_by([("episode_id", "ascending")])
    r = run_python(generate_code(first_run["spec"], out, first_run["results"]), prefect_api)
    expected = 1 + r["branches"] + 1  # annotate, branches, materialise
    states = task_states(r["flow_run_id"], expected)
    assert len(states) == expected and set(states.values()) == {"Cached"}, states
    assert r["commit_cached"] and r["version"] == first_run["result"]["version"]
    assert r["written"] == 0 and r["unchanged"] == r["episodes"]  # this run wrote nothing
    assert [v.version for v in list_versions(out)] == [1]
    after = open_frames(out).to_table(columns=["episode_id", "frame"]).sort_by([("episode_id", "ascending")])
    assert after.equals(before)


def test_changing_one_placement_recomputes_only_its_branches(first_run, prefect_api, tmp_path):
    moved = [dict(p) for p in PLACEMENTS]
    moved[1] = {"cube": [-0.05, 0.01, 0.0], "bin": [0.03, -0.02, 0.0]}
    spec = toy_spec(tmp_path / "spec.yaml", str(first_run["root"] / "src"), placements=moved)
    out = str(tmp_path / "ds")
    r0 = run_python(generate_code(first_run["spec"], out, first_run["results"]), prefect_api)
    r1 = run_python(generate_code(spec, out, first_run["results"]), prefect_api)
    assert r0["cached_branches"] == r0["branches"]
    assert r1["branches"] - r1["cached_branches"] == len(SOURCE_IDS)
    states = task_states(r1["flow_run_id"], r1["branches"] + 2)
    computed = sorted(name for name, state in states.items() if state == "Completed")
    assert computed == sorted(
        [f"generate-{s}-p1" for s in SOURCE_IDS] + ["annotate-spec", f"materialise-{r1['tag']}"]
    )
    d = diff_versions(out, r0["version"], r1["version"])
    assert not d.added and not d.removed
    assert sorted(d.changed) == sorted(f"toy-{s}-p001-q{q}" for s in SOURCE_IDS for q in range(9))


def test_a_spec_regenerated_with_fewer_placements_leaves_exactly_its_new_episodes(
    first_run, prefect_api, tmp_path
):
    out, src, results = str(tmp_path / "ds"), str(first_run["root"] / "src"), first_run["results"]
    run_python(generate_code(first_run["spec"], out, results), prefect_api)
    other = toy_spec(tmp_path / "other.yaml", src, name="other", placements=PLACEMENTS[:1])
    run_python(generate_code(other, out, results), prefect_api)
    fewer = toy_spec(tmp_path / "fewer.yaml", src, placements=PLACEMENTS[:1])
    r = run_python(generate_code(fewer, out, results), prefect_api)
    per_placement = len(SOURCE_IDS) * 9
    toy = {f"toy-{s}-p000-q{q}" for s in SOURCE_IDS for q in range(9)}
    others = {f"other-{s}-p000-q{q}" for s in SOURCE_IDS for q in range(9)}
    assert set(open_episodes(out).to_table(columns=["episode_id"])["episode_id"].to_pylist()) == toy | others
    assert set(pc.unique(open_frames(out).to_table(columns=["episode_id"])["episode_id"]).to_pylist()) == (
        toy | others
    )
    assert [v.version for v in list_versions(out)] == [1, 2, 3] and r["version"] == 3  # one new version
    assert r["deleted"] == 2 * per_placement and r["episodes"] == per_placement
    assert r["held"] == 2 * per_placement and r["by_spec"] == {"other": per_placement, "toy": per_placement}
    summary = run_artifacts(r["flow_run_id"])["generate-summary"].data
    assert f"{2 * per_placement} episodes (other {per_placement}, toy {per_placement})" in summary


def test_a_cached_commit_is_not_trusted_once_the_dataset_lost_it(first_run, prefect_api, tmp_path):
    out = str(tmp_path / "ds")
    other = read_episodes(first_run["out"], ["toy-toy-0-p000-q0"])[0]
    materialise(out, [dataclasses.replace(other, meta=other.meta.model_copy(update={"episode_id": "other"}))])
    r = run_python(generate_code(first_run["spec"], out, first_run["results"]), prefect_api)
    assert r["version"] == 2 and not r["commit_cached"]  # a new dataset: its commit is not cached
    restore_version(out, 1)  # back to before the generated commit
    r = run_python(generate_code(first_run["spec"], out, first_run["results"]), prefect_api)
    assert not r["commit_cached"] and r["cached_branches"] == r["branches"]
    assert r["written"] == r["episodes"] and len(read_episodes(out)) == r["episodes"] + 1


KILL_IN_COMMIT = """
import os, sys, time
import storage.write as w
real, calls = w.merge_commit, []
def merge(uri, *args):
    calls.append(uri)
    if len(calls) == 2:  # frames committed, episodes not yet
        open(os.environ["UMIGEN_TEST_MARK"], "w").close()
        time.sleep(600)
    return real(uri, *args)
w.merge_commit = merge
"""


def test_sigkill_during_materialisation_keeps_previous_version_and_rerun_completes(
    first_run, prefect_api, tmp_path
):
    out = str(tmp_path / "ds")
    old = run_python(generate_code(first_run["spec"], out, first_run["results"]), prefect_api)
    grown = [*PLACEMENTS, {"cube": [0.0, -0.04, 0.0], "bin": [0.02, 0.02, 0.0]}]
    spec = toy_spec(tmp_path / "spec.yaml", str(first_run["root"] / "src"), placements=grown)
    mark = tmp_path / "in-commit"
    code = KILL_IN_COMMIT + generate_code(spec, out, first_run["results"])
    proc = subprocess.Popen(
        [sys.executable, "-c", code], env=child_env(prefect_api, UMIGEN_TEST_MARK=str(mark)), cwd=ROOT
    )
    deadline = time.monotonic() + 240
    while not mark.exists():
        assert proc.poll() is None and time.monotonic() < deadline, "never reached the commit"
        time.sleep(0.1)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(read_episodes(out)) == old["episodes"]  # the previous version reads whole
    r = run_python(generate_code(spec, out, first_run["results"]), prefect_api)
    n = len(SOURCE_IDS) * len(grown) * 9
    assert r["episodes"] == n and r["branches"] - r["cached_branches"] == 0  # killed run's branches kept
    ids = open_episodes(out).to_table(columns=["episode_id"])["episode_id"]
    assert len(ids) == len(pc.unique(ids)) == n
    frames = open_frames(out).to_table(columns=["episode_id", "frame"])
    keys = pc.binary_join_element_wise(frames["episode_id"], pc.cast(frames["frame"], "string"), "#")
    assert len(keys) == len(pc.unique(keys)) == n * LENGTH


def test_two_flows_writing_one_dataset_at_once_lose_nothing(first_run, prefect_api, tmp_path):
    """Two child processes (fresh interpreters: Lance is not fork-safe) enter the commit at the same
    moment; the second to take the dataset's writer lease writes its episodes after the first."""
    barrier = """
import os, time
import tasks.materialise as m
real = m.materialise
def materialise(*args, **kwargs):
    open(os.environ["UMIGEN_TEST_MARK"] + "." + os.environ["UMIGEN_TEST_NAME"], "w").close()
    here = os.path.dirname(os.environ["UMIGEN_TEST_MARK"])
    while len([p for p in os.listdir(here) if p.startswith("go.")]) < 2:
        time.sleep(0.01)
    return real(*args, **kwargs)
m.materialise = materialise
"""
    out, src = str(tmp_path / "ds"), str(first_run["root"] / "src")
    procs = []
    for name in ("a", "b"):
        spec = toy_spec(tmp_path / f"{name}.yaml", src, name=name)
        code = barrier + generate_code(spec, out, tmp_path / f"results-{name}")
        env = child_env(prefect_api, UMIGEN_TEST_MARK=str(tmp_path / "go"), UMIGEN_TEST_NAME=name)
        procs.append(
            subprocess.Popen([sys.executable, "-c", code], env=env, cwd=ROOT, stderr=subprocess.PIPE)
        )
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err.decode()[-4000:]
    ids = open_episodes(out).to_table(columns=["episode_id"])["episode_id"].to_pylist()
    n = len(SOURCE_IDS) * PER_SOURCE
    assert len(ids) == len(set(ids)) == 2 * n
    assert {i.split("-")[0] for i in ids} == {"a", "b"}
    assert open_frames(out).count_rows() == 2 * n * LENGTH


def test_each_task_run_logs_in_a_line_what_it_did(first_run):
    import re

    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import LogFilter, LogFilterFlowRunId

    flt = LogFilter(flow_run_id=LogFilterFlowRunId(any_=[first_run["result"]["flow_run_id"]]))
    with get_client(sync_client=True) as client:
        messages = [log.message for log in client.read_logs(log_filter=flt)]
    n = len(SOURCE_IDS) * PER_SOURCE
    assert (
        f"annotate toy: 2 source episode(s) × {len(PLACEMENTS)} placements × 9 perturbation(s) = "
        f"{n} episodes to generate" in messages
    )
    assert any(re.fullmatch(r"toy-0-p\d+: 9 episodes, [\d,]+ frames, \d+\.\d s", m) for m in messages)
    assert any(
        re.fullmatch(
            rf".*/ds@1 \(tag toy-\w+\): {n} episodes written, 0 unchanged, 0 deleted, [\d,]+ frame rows", m
        )
        for m in messages
    )
