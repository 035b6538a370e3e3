"""Small inputs for flow tests and a way to run a flow in a NEW process against the test API.

Sources are the hand-built toy episode of tests/generation/synthetic.py (34 frames, 600 points), two
seeds of it stored in a Lance dataset; specs generate 9 perturbations per placement (so one branch per
source × placement). Sessions are the bundled example at 160 × 120.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from flows.runtime import QUIET_ENV
from storage import materialise
from tasks.specs import write_spec
from tests.generation.synthetic import synthetic_episode, synthetic_spec

ROOT = Path(__file__).resolve().parents[2]
SOURCE_IDS = ["toy-0", "toy-1"]
PLACEMENTS = [
    {"cube": [0.05, -0.03, 0.0], "bin": [-0.02, 0.04, 0.0]},
    {"cube": [-0.04, 0.02, 0.0], "bin": [0.03, -0.02, 0.0]},
    {"cube": [0.02, 0.05, 0.0], "bin": [0.0, 0.0, 0.0]},
]
QUIET = QUIET_ENV


def toy_sources(uri: str) -> list[str]:
    """Write the two toy source episodes to the dataset at ``uri``; returns their ids."""
    eps = []
    for seed, eid in enumerate(SOURCE_IDS):
        ep = synthetic_episode(seed=seed)
        eps.append(dataclasses.replace(ep, meta=ep.meta.model_copy(update={"episode_id": eid})))
    materialise(uri, eps, tag="sources")
    return SOURCE_IDS


def toy_spec(path: Path, source_uri: str, name: str = "toy", placements: list | None = None) -> Path:
    """A spec over the toy sources: ``placements`` × 9 perturbations each, VAO off."""
    spec = synthetic_spec(
        name=name,
        source={"uri": source_uri, "format": "lance", "episodes": SOURCE_IDS},
        placements=placements or PLACEMENTS,
        perturbations={"count": 9, "spacing_m": 0.01},
    )
    return write_spec(spec, path)


def child_env(api_url: str, **extra: str) -> dict[str, str]:
    env = {**os.environ, **QUIET, "PREFECT_API_URL": api_url, "PYTHONPATH": str(ROOT), **extra}
    return env


def run_python(code: str, api_url: str, timeout: float = 300, **env: str) -> Any:
    """Run ``code`` in a fresh interpreter against the test API; returns the JSON its last line prints."""
    proc = subprocess.run(
        [sys.executable, "-c", code],
        env=child_env(api_url, **env),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def generate_code(spec: Path | list[Path], out: str, results: Path, runner: str = "thread") -> str:
    """Python that runs the generate flow and prints its result as JSON."""
    specs = [str(s) for s in (spec if isinstance(spec, list) else [spec])]
    return (
        "from pathlib import Path\n"
        "from flows.generate import generate\n"
        "from flows.models import GenerateParams\n"
        "from flows.runtime import task_runner\n"
        f"specs = [Path(s) for s in {specs!r}]\n"
        f"p = GenerateParams(specs=specs, out={out!r}, results=Path({str(results)!r}))\n"
        f"r = generate.with_options(task_runner=task_runner({runner!r}))(p)\n"
        "print(r.model_dump_json())\n"
    )


def task_states(flow_run_id: str, expected: int, timeout_s: float = 30.0) -> dict[str, str]:
    """Task run name → state name of a flow run, once ``expected`` task runs reached a final state."""
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import FlowRunFilter, FlowRunFilterId

    deadline = time.monotonic() + timeout_s
    with get_client(sync_client=True) as client:
        while True:
            runs = client.read_task_runs(
                flow_run_filter=FlowRunFilter(id=FlowRunFilterId(any_=[flow_run_id]))
            )
            states = {r.name: r.state.name for r in runs if r.state is not None and r.state.is_final()}
            if len(states) >= expected or time.monotonic() > deadline:
                return states
            time.sleep(0.2)


def example_sessions(root: Path, n: int = 1) -> list[Path]:
    """``n`` bundled example sessions at 160 × 120 (a few seconds each)."""
    from umigen.example import make_example_sessions

    return make_example_sessions(root, n_demos=n, width=160, height=120)
