"""The event a finished collection session emits, which deployments trigger on (deploy/)."""

from __future__ import annotations

SESSION_COLLECTED = "umigen.session.collected"
"""Emitted once per session after its episode is materialised; payload: ``session`` (folder),
``episode_id``, ``dataset`` (URI), ``version`` (frames version); resource ``umigen.session.<id>``."""


def emit_session_collected(session: str, episode_id: str, dataset: str, version: int) -> None:
    from prefect.events import emit_event

    emit_event(
        event=SESSION_COLLECTED,
        resource={"prefect.resource.id": f"umigen.session.{episode_id}", "umigen.dataset": dataset},
        payload={"session": session, "episode_id": episode_id, "dataset": dataset, "version": version},
    )
