"""Materialise episodes into a dataset as one tagged Lance commit with lineage.

Its cache key is the content of what it writes (target URI, episodes, tag, lineage; not the flow run
id), so a re-run that would write the same thing is Cached instead of repeated. The cached result is
trusted only while the dataset still holds those episodes (``WhileOutputHolds``): after the dataset was
deleted or restored to an older version, the write runs again.

A generation run replaces its specs' own episodes (``of_specs``): the version it commits holds exactly
what the specs generate now, the episodes they no longer generate deleted in the same commit; other
specs' and recorded episodes stay.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from prefect import task

from schemas.episode import Episode, EpisodeMeta
from storage import MaterialiseResult, materialise
from storage.write import Replaces, stored_hashes, stored_replaced
from tasks.caching import bind, cached, episode_hash, remembering_hashes
from tasks.logs import say
from umigen.generation.synthesize import generated_episode_id


def of_specs(names: list[str] | None) -> Replaces | None:
    """Which stored episodes a run of the specs ``names`` replaces: those one of these specs generated,
    the episode naming that spec (``EpisodeMeta.spec_name``; or none, when written before episodes
    named their spec) and bearing the id the spec gives its source, placement and perturbation (an
    episode copied under another id stays). None: no spec, none."""
    if not names:
        return None

    def replaces(meta: EpisodeMeta) -> bool:
        lin = meta.lineage
        if not lin.generated or lin.source_episode_id is None or lin.placement_id is None:
            return False
        pert = lin.perturbation_id or 0
        return any(
            meta.spec_name in (None, n)
            and meta.episode_id == generated_episode_id(n, lin.source_episode_id, lin.placement_id, pert)
            for n in names
        )

    return replaces


def dataset_holds(inputs: dict[str, Any]) -> bool:
    """Whether the dataset at ``inputs["uri"]`` holds every one of ``inputs["episodes"]`` as given, and
    none of the episodes they replace besides."""
    stored = stored_hashes(inputs["uri"])
    given = {e.meta.episode_id for e in inputs["episodes"]}
    if not all(stored.get(e.meta.episode_id) == episode_hash(e) for e in inputs["episodes"]):
        return False
    replaces = of_specs(inputs.get("replace_specs"))
    return not stored_replaced(inputs["uri"], replaces, given)


def _run_name() -> str:
    from prefect.runtime import task_run

    return f"materialise-{task_run.parameters.get('tag') or task_run.parameters.get('default_tag')}"


@task(
    name="materialise",
    task_run_name=_run_name,
    **cached(exclude=("flow_run_id",), holds=dataset_holds),
)
def materialise_episodes(
    uri: str,
    episodes: list[Episode],
    tag: str | None = None,
    default_tag: str | None = None,
    lineage: dict[str, str] | None = None,
    flow_run_id: str | None = None,
    replace_specs: list[str] | None = None,
) -> MaterialiseResult:
    """Write ``episodes`` to the dataset at ``uri`` in one commit per table (``storage.materialise``);
    the stored episodes of the specs ``replace_specs`` that ``episodes`` lacks are deleted in it."""
    hashes = {e.meta.episode_id: episode_hash(e) for e in episodes}
    written = materialise(
        uri,
        episodes,
        tag=tag,
        default_tag=default_tag,
        lineage=lineage,
        flow_run_id=flow_run_id,
        hashes=hashes,
        replaces=of_specs(replace_specs),
    )
    say(
        f"{uri}@{written.frames_version} (tag {written.tag}): {written.episodes_written} episodes written, "
        f"{written.episodes_unchanged} unchanged, {written.episodes_deleted} deleted, "
        f"{written.frame_rows_written:,} frame rows"
    )
    return written


@dataclasses.dataclass(frozen=True)
class Commit:
    """What a flow's commit did in this run: ``result``, and whether the task was ``cached`` (then
    nothing was written in this run: every episode counts as unchanged)."""

    result: MaterialiseResult
    cached: bool


def commit_episodes(results: Path | None, uri: str, episodes: list[Episode], **options: Any) -> Commit:
    """Call ``materialise_episodes`` (results bound to ``results``) so that its cache key and its body
    hash each episode once between them (``remembering_hashes``); ``options`` as for the task call."""
    with remembering_hashes():
        state = bind(materialise_episodes, results)(uri, episodes, return_state=True, **options)
    result, cached = state.result(), state.name == "Cached"
    if cached:
        result = dataclasses.replace(
            result,
            episodes_written=0,
            episodes_unchanged=len(episodes),
            frame_rows_written=0,
            episodes_deleted=0,
        )
    return Commit(result, cached)
