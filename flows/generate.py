"""The ``generate`` flow: spec(s) → annotate → fan-out of cached branches → ONE tagged Lance commit.

Each spec is annotated (its job loaded and checked), then split into one task per source episode ×
placement (its perturbations batched), run on the flow's task runner (threads here; Dask via
``with_options(task_runner=...)``). All generated episodes go to the dataset in one materialisation, replacing
the specs' own earlier episodes (those they no longer generate are deleted in it),
tagged with a readable name (``<spec names>-<hash of spec and source hashes>`` unless given) and carrying
the lineage: flow run id, spec hashes, source content hashes, code version. A markdown artifact per spec
holds the annotation it used; a progress artifact follows the fan-out; a table artifact lists the
branches; a markdown artifact sums up with the version.
"""

from __future__ import annotations

import json

from prefect import flow
from prefect.futures import as_completed
from prefect.runtime import flow_run

from flows import artifacts
from flows.models import NO_SPEC, GenerateParams, GenerateResult
from flows.runtime import claim_run
from storage.read import DatasetRef, spec_counts
from tasks.caching import bind, code_version, fingerprint
from tasks.generate import JobPlan, annotate, generate_branch, inputs_fingerprint
from tasks.logs import fill
from tasks.materialise import commit_episodes
from tasks.progress import report


def default_tag(plans: list[JobPlan]) -> str:
    """``<spec names>-<hash of specs, sources and generation code>`` (materialise adds ``.2``, ``.3``…
    when that already names another version: a tag names one version). Equal inputs and code give
    equal episodes, so a re-run's commit keeps the tag."""
    names = "+".join(dict.fromkeys(p.spec.name for p in plans))
    inputs = fingerprint([(p.spec_hash, p.source_hashes) for p in plans], code_version(generate_branch))
    return f"{names}-{inputs[:8]}"


def lineage(plans: list[JobPlan]) -> dict[str, str]:
    return {
        "flow": "generate",
        "spec_hash": ",".join(p.spec_hash for p in plans),
        "specs": json.dumps([p.spec_path for p in plans]),
        "source_hashes": json.dumps(
            {sid: h for p in plans for sid, h in zip(p.source_ids, p.source_hashes, strict=True)}
        ),
        "code_version": code_version(generate_branch),
    }


def vao_columns(spec, episodes: list) -> dict[str, object]:
    """Points per generated frame of a branch: mean, fewest, and the mean as a share of ``points``."""
    if not episodes:
        return {"points mean": None, "points fewest": None, "VAO fill %": None}
    mean, least = fill(episodes, spec.points)
    return {
        "points mean": round(mean * spec.points),
        "points fewest": least,
        "VAO fill %": round(100 * mean, 1) if spec.vao.enabled else None,
    }


def _pictures(out: str, version: int, episodes: list) -> None:
    """The first and last generated episodes beside their source frames, as picture artifacts."""
    from tasks.viz import episode_png

    chosen = episodes[:1] if len(episodes) == 1 else [episodes[0], episodes[-1]]
    for n, ep in enumerate(chosen):
        eid = ep.meta.episode_id
        caption = f"`{out}@{version}`: source frame (left) and generated frame (right); grey: removed by VAO"
        artifacts.picture(f"generate-picture-{n}", f"{eid}", episode_png(f"{out}@{version}", eid), caption)


@flow(name="generate", persist_result=False)
def generate(params: GenerateParams) -> GenerateResult:
    """Generate every spec's fan-out and materialise it into ``params.out`` as one commit; on failure
    an artifact names the input at fault."""
    with artifacts.failure("generate-failure", "generate"):
        return _generate(params)


def _generate(params: GenerateParams) -> GenerateResult:
    claim_run()
    annotate_t, generate_t = bind(annotate, params.results), bind(generate_branch, params.results)
    specs = [s.resolve() for s in params.specs]
    plan_futures = [annotate_t.submit(s, inputs_fingerprint(s)) for s in specs]
    plans = [f.result() for f in plan_futures]
    branches = [b for plan in plans for b in plan.branches(params.min_episodes_per_task)]
    progress = artifacts.FanoutProgress("generate-fanout", len(branches), f"{len(branches)} branches")
    futures = {generate_t.submit(b): b for b in branches}
    for plan in plans:
        artifacts.annotation(plan.spec.name, plan.annotations)
    fetched = {}
    for f in as_completed(list(futures)):
        fetched[f] = f.result()  # on Dask, fetched while the other branches still run
        progress.advance()
        report("generate", progress.done, len(branches))
    done = [(b, fetched[f], f.state.name) for f, b in futures.items()]
    episodes = [e for _, eps, _ in done for e in eps]
    commit = commit_episodes(
        params.results,
        params.out,
        episodes,
        tag=params.tag,
        default_tag=default_tag(plans),
        lineage=lineage(plans),
        flow_run_id=str(flow_run.id),
        replace_specs=sorted({p.spec.name for p in plans}),
    )
    written = commit.result
    held = spec_counts(DatasetRef(params.out, written.frames_version))
    by_spec = {name or NO_SPEC: n for name, n in held.items()}
    artifacts.table(
        "generated-episodes",
        [
            {
                "spec": b.spec.name,
                "source": b.source_id,
                "placements": ",".join(map(str, b.placement_ids)),
                "episodes": len(eps),
                "frames": sum(e.length for e in eps),
                **vao_columns(b.spec, eps),
                "state": state,
            }
            for b, eps, state in done
        ],
        "generated episodes by source and placement, with VAO's points per frame",
    )
    if params.pictures and written.episodes_written and episodes:
        _pictures(params.out, written.frames_version, episodes)
    cached = sum(state == "Cached" for _, _, state in done)
    result = GenerateResult(
        flow_run_id=str(flow_run.id),
        dataset=params.out,
        version=written.frames_version,
        tag=written.tag,
        episodes=len(episodes),
        written=written.episodes_written,
        unchanged=written.episodes_unchanged,
        branches=len(branches),
        cached_branches=cached,
        commit_cached=commit.cached,
        deleted=written.episodes_deleted,
        held=sum(by_spec.values()),
        by_spec=by_spec,
    )
    artifacts.summary(
        "generate-summary",
        f"Generated {result.episodes} episodes into {params.out}@{result.version}",
        {
            "dataset version": f"{params.out}@{result.version}",
            "tag": result.tag,
            "episodes written / unchanged / deleted": (
                f"{result.written} / {result.unchanged} / {result.deleted}"
            ),
            "the version holds": result.holds(),
            "branches computed / cached": f"{result.branches - cached} / {cached}",
            "specs": ", ".join(p.spec.name for p in plans),
        },
    )
    return result
