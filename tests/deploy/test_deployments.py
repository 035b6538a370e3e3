"""Deployments against a REAL Prefect server started here: the collection event triggers a
regeneration run that completes; the cron deployment is scheduled; both register on a process pool."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from deploy.deployments import DEFAULT_CRON, ON_COLLECTION, SCHEDULED
from flows.models import RegenerateParams
from flows.runtime import prefect_server
from storage import read_episodes
from tests.flows.support import QUIET, ROOT, toy_sources, toy_spec

pytestmark = pytest.mark.timeout(400)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """``prefect server start`` on 127.0.0.1, a free port and a fresh PREFECT_HOME."""
    home = tmp_path_factory.mktemp("prefect-home")
    env = {**os.environ, **QUIET, "PREFECT_HOME": str(home), "PREFECT_UI_ENABLED": "false"}
    server = prefect_server(env)
    server.wait(timeout_s=240)
    yield server.url
    server.stop()


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("deploy")
    toy_sources(str(root / "recorded"))
    template = toy_spec(root / "template.yaml", "replaced")
    return RegenerateParams(
        template=template, recorded=str(root / "recorded"), out=str(root / "out"), results=root / "results"
    )


def _client(url: str):
    from prefect.client.orchestration import SyncPrefectClient

    return SyncPrefectClient(url)


def _wait_for(what, timeout_s: float, poll_s: float = 0.5):
    deadline = time.monotonic() + timeout_s
    while True:
        value = what()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(poll_s)


def test_a_collected_session_triggers_a_regeneration_that_completes(server, inputs):
    env = {**os.environ, **QUIET, "PREFECT_API_URL": server, "PYTHONPATH": str(ROOT)}
    env["PREFECT_RUNNER_POLL_FREQUENCY"] = "1"
    code = (
        "from pathlib import Path\nfrom deploy.serve import serve\n"
        f"serve(Path({str(inputs.template)!r}), {inputs.recorded!r}, {inputs.out!r}, cron={DEFAULT_CRON!r}, "
        f"results=Path({str(inputs.results)!r}))\n"
    )
    serving = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=ROOT, start_new_session=True)
    try:
        with _client(server) as client:
            names = ("regenerate/" + ON_COLLECTION, "regenerate/" + SCHEDULED)

            def deployments():
                try:
                    return [client.read_deployment_by_name(n) for n in names]
                except Exception:
                    return None

            on_collection, scheduled = _wait_for(deployments, 120)
            assert scheduled.schedules[0].schedule.cron == DEFAULT_CRON
            time.sleep(2)  # the triggers service loads new automations on its next tick
            emit = (
                "from flows.events import emit_session_collected\n"
                f"emit_session_collected('session', 'toy-0', {inputs.recorded!r}, 1)\n"
            )
            subprocess.run([sys.executable, "-c", emit], env=env, cwd=ROOT, check=True, timeout=120)

            def finished():
                from prefect.client.schemas.filters import DeploymentFilter, DeploymentFilterId

                runs = client.read_flow_runs(
                    deployment_filter=DeploymentFilter(id=DeploymentFilterId(any_=[on_collection.id]))
                )
                return [r for r in runs if r.state is not None and r.state.is_final()]

            [run] = _wait_for(finished, 240, poll_s=1)
            assert run.state.is_completed(), run.state
        assert len(read_episodes(inputs.out)) == 2 * 3 * 9
    finally:
        os.killpg(serving.pid, signal.SIGTERM)
        serving.wait(timeout=60)


def test_both_deployments_register_on_a_process_work_pool(server, inputs):
    from prefect.settings import PREFECT_API_URL, temporary_settings

    from deploy.deployments import deploy_to_pool

    with temporary_settings(updates={PREFECT_API_URL: server}):
        ids = deploy_to_pool(inputs, "umigen-test-pool")
        with _client(server) as client:
            assert client.read_work_pool("umigen-test-pool").type == "process"
            deployments = [client.read_deployment(i) for i in ids]
    assert {d.name for d in deployments} == {ON_COLLECTION, SCHEDULED}
    assert {d.work_pool_name for d in deployments} == {"umigen-test-pool"}
    assert {d.entrypoint for d in deployments} == {"flows/regenerate.py:regenerate"}
    assert all(d.parameters["params"]["out"] == inputs.out for d in deployments)
    assert all(str(ROOT) in f"{d.path} {d.pull_steps}" for d in deployments)  # runs from this checkout
