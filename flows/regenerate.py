"""The ``regenerate`` flow: a spec template applied to every episode of the latest version of the
recorded dataset, generated into the output dataset. Cached branches make it incremental: after a new
session is collected, only that session's branches are computed. The deployments in deploy/ run it."""

from __future__ import annotations

from prefect import flow

from flows.generate import generate
from flows.models import GenerateParams, GenerateResult, RegenerateParams
from flows.runtime import claim_run
from tasks.caching import fingerprint, results_dir
from tasks.specs import recorded_episodes, spec_for, write_spec


@flow(name="regenerate", persist_result=False)
def regenerate(params: RegenerateParams) -> GenerateResult:
    claim_run()
    ids = recorded_episodes(params.recorded)
    if not ids:
        raise ValueError(f"{params.recorded}: episodes: no recorded episodes to generate from")
    spec = spec_for(params.template, params.recorded, ids)
    name = f"{params.template.stem}-{fingerprint(spec)[:12]}.yaml"
    path = write_spec(spec, results_dir(params.results) / "specs" / name)
    return generate(GenerateParams(specs=[path], out=params.out, results=params.results))
