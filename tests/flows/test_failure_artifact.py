"""A failed run leaves an artifact naming the input at fault."""

from __future__ import annotations

from tasks.specs import write_spec
from tests.flows.support import run_python, toy_sources
from tests.generation.synthetic import synthetic_spec


def test_a_failed_generate_run_names_the_spec_and_field_at_fault(tmp_path, prefect_api):
    toy_sources(str(tmp_path / "src"))
    spec = synthetic_spec(
        name="bad", source={"uri": str(tmp_path / "src"), "format": "lance", "episodes": ["nope"]}
    )
    path = write_spec(spec, tmp_path / "bad.yaml")
    code = (
        "import json\n"
        "from pathlib import Path\n"
        "from flows.generate import generate\n"
        "from flows.models import GenerateParams\n"
        f"p = GenerateParams(specs=[Path({str(path)!r})], out={str(tmp_path / 'ds')!r},\n"
        f"    results=Path({str(tmp_path / 'r')!r}))\n"
        "state = generate(p, return_state=True)\n"
        "print(json.dumps({'state': state.name, 'run': str(state.state_details.flow_run_id)}))\n"
    )
    r = run_python(code, prefect_api)
    assert r["state"] == "Failed"
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterFlowRunId

    flt = ArtifactFilter(flow_run_id=ArtifactFilterFlowRunId(any_=[r["run"]]))
    with get_client(sync_client=True) as client:
        (failure,) = [a for a in client.read_artifacts(artifact_filter=flt) if a.key == "generate-failure"]
    assert "# generate failed" in failure.data
    assert f"| input at fault | `{path}` |" in failure.data and "source.episodes" in failure.data
