"""The two deployments of the ``regenerate`` flow, for one dataset and spec template.

- ``on-collection``: triggered by ``umigen.session.collected`` (emitted by ``umigen ingest``, the
  ``collect`` flow and the inbox watcher) about the recorded dataset;
- ``scheduled``: on a cron schedule (regenerates from the latest version of the recorded dataset).

Both run ``regenerate`` with the same parameters; cached branches make each run incremental.
"""

from __future__ import annotations

from pathlib import Path

from prefect.deployments.runner import RunnerDeployment
from prefect.events import DeploymentEventTrigger

from flows.events import SESSION_COLLECTED
from flows.models import RegenerateParams
from flows.regenerate import regenerate
from flows.runtime import synchronous

ROOT = Path(__file__).resolve().parents[1]
ENTRYPOINT = "flows/regenerate.py:regenerate"
ON_COLLECTION, SCHEDULED = "on-collection", "scheduled"
DEFAULT_CRON = "0 3 * * *"


def collection_trigger(dataset: str) -> DeploymentEventTrigger:
    """Fires on every ``umigen.session.collected`` event about the recorded ``dataset``."""
    return DeploymentEventTrigger(
        name="session collected",
        expect={SESSION_COLLECTED},
        match={"prefect.resource.id": "umigen.session.*", "umigen.dataset": dataset},
        threshold=1,
    )


def deployment_kwargs(params: RegenerateParams, cron: str | None) -> dict[str, dict]:
    """``to_deployment`` / ``deploy`` keyword arguments of each deployment, by name."""
    parameters = {"params": params.model_dump(mode="json")}
    tags = ["umigen", "regenerate"]
    out = {
        ON_COLLECTION: {
            "parameters": parameters,
            "triggers": [collection_trigger(params.recorded)],
            "tags": tags,
        }
    }
    if cron:
        out[SCHEDULED] = {"parameters": parameters, "cron": cron, "tags": tags}
    return out


def served_deployments(params: RegenerateParams, cron: str | None = DEFAULT_CRON) -> list[RunnerDeployment]:
    """Deployments for ``prefect.serve`` (runs execute in subprocesses of the serving process)."""
    return [
        synchronous(regenerate.to_deployment(name=name, **kw))
        for name, kw in deployment_kwargs(params, cron).items()
    ]


def ensure_process_pool(pool: str) -> None:
    """Create the ``process`` work pool ``pool`` unless it exists."""
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.actions import WorkPoolCreate
    from prefect.exceptions import ObjectNotFound

    with get_client(sync_client=True) as client:
        try:
            existing = client.read_work_pool(pool)
        except ObjectNotFound:
            client.create_work_pool(WorkPoolCreate(name=pool, type="process"))
            return
        if existing.type != "process":
            raise ValueError(f"work pool {pool!r} exists with type {existing.type!r}, not 'process'")


def deploy_to_pool(params: RegenerateParams, pool: str, cron: str | None = DEFAULT_CRON) -> list[str]:
    """Register both deployments on the ``process`` work pool ``pool`` (code from this checkout);
    returns their ids. A ``prefect worker start --pool <pool>`` runs them."""
    ensure_process_pool(pool)
    source = synchronous(regenerate.from_source(source=str(ROOT), entrypoint=ENTRYPOINT))
    return [
        str(
            source.deploy(
                name=name, work_pool_name=pool, build=False, push=False, print_next_steps=False, **kw
            )
        )
        for name, kw in deployment_kwargs(params, cron).items()
    ]
