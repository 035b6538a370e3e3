"""A writer killed at the commit boundary (its frames committed, its episodes not), for ingest and
generate: readers keep seeing the previous complete version, the re-run completes the dataset, and
the killed run shows as Crashed once the next flow starts (not RUNNING forever)."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys

import numpy as np
from typer.testing import CliRunner

from flows.cli import app
from flows.collect import collect
from flows.generate import generate
from flows.models import CollectParams, GenerateParams
from storage import list_versions, open_frames, read_episodes
from storage.write import content_hash, stored_hashes
from tests.flows.support import ROOT, child_env, example_sessions, toy_sources, toy_spec

KILLED_AT_THE_BOUNDARY = """
import os, signal, sys
import storage.write
from flows.cli import main

merge = storage.write.merge_commit


def killed_before_the_episodes_commit(uri, *args, **kwargs):
    if uri.endswith("episodes.lance"):
        os.kill(os.getpid(), signal.SIGKILL)
    return merge(uri, *args, **kwargs)


storage.write.merge_commit = killed_before_the_episodes_commit
sys.argv = ["umigen", *sys.argv[1:]]
main()
"""


def killed_umigen(api: str, *args: str) -> int:
    """The ``umigen`` command in a new process, SIGKILLed right after its frames commit; its pid."""
    proc = subprocess.Popen(
        [sys.executable, "-c", KILLED_AT_THE_BOUNDARY, *args],
        env=child_env(api),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == -signal.SIGKILL, stderr[-2000:]
    return proc.pid


def flow_run_state(pid: int) -> str:
    """The state of the flow run that process ``pid`` of this host ran."""
    from prefect.client.orchestration import get_client

    with get_client(sync_client=True) as client:
        (run,) = [
            r
            for r in client.read_flow_runs(limit=200)
            if r.infrastructure_pid == f"{socket.gethostname()}:{pid}"
        ]
    return run.state.name


def _complete_state(uri: str) -> tuple[int, dict[str, str]]:
    """The version ``URI`` reads and the content hash of each of its episodes, as read back."""
    return open_frames(uri).version, {e.meta.episode_id: content_hash(e) for e in read_episodes(uri)}


def test_an_ingest_killed_at_the_commit_boundary(prefect_api, tmp_path):
    first, second = example_sessions(tmp_path / "sessions", n=2)
    out = str(tmp_path / "ds")
    collect(CollectParams(sessions=[first], out=out, points=256, results=tmp_path / "r"))
    before = _complete_state(out)
    args = ["ingest", str(second), "--out", out, "--points", "256", "--results", str(tmp_path / "r")]
    killed = killed_umigen(prefect_api, *args)
    assert _complete_state(out) == before  # what readers see: the previous complete version
    assert [v.complete for v in list_versions(out)] == [True, False]  # its frames were committed
    shown = CliRunner().invoke(app, ["data", "show", out])
    assert shown.stderr.startswith(f"warning: {out}: version 2 holds frames without their episodes")
    assert flow_run_state(killed) == "Running"
    again = collect(CollectParams(sessions=[second], out=out, points=256, results=tmp_path / "r"))
    assert again.written == 1
    assert flow_run_state(killed) == "Crashed"
    number, episodes = _complete_state(out)
    assert number == 3 and sorted(episodes) == sorted([*before[1], "umigen-example-seed0-demo1"])
    assert episodes == stored_hashes(out)


def test_a_generate_rewriting_episodes_killed_at_the_commit_boundary(prefect_api, tmp_path):
    """The killed run rewrites the stored episodes with new content: readers must not pair its new
    frames with the old episode rows."""
    toy_sources(str(tmp_path / "src"))
    out = str(tmp_path / "ds")
    placements = [{"cube": [0.03, 0.0, 0.0]}]
    spec = toy_spec(tmp_path / "spec.yaml", str(tmp_path / "src"), placements=placements)
    generate(GenerateParams(specs=[spec], out=out, results=tmp_path / "r"))
    before = _complete_state(out)
    old = read_episodes(out, ["toy-toy-0-p000-q4"])[0]
    toy_spec(spec, str(tmp_path / "src"), placements=[{"cube": [-0.03, 0.02, 0.0]}])  # same ids
    args = ["generate", str(spec), "--out", out, "--results", str(tmp_path / "r")]
    killed_umigen(prefect_api, *args)
    assert _complete_state(out) == before
    np.testing.assert_array_equal(read_episodes(out, ["toy-toy-0-p000-q4"])[0].point_cloud, old.point_cloud)
    again = generate(GenerateParams(specs=[spec], out=out, results=tmp_path / "r"))
    assert again.written == 18 and again.cached_branches == again.branches  # the killed run's branches
    number, episodes = _complete_state(out)
    assert number == 3 and episodes.keys() == before[1].keys() and episodes != before[1]
    assert episodes == stored_hashes(out)
