"""The ``sim-collect`` flow: scripted-expert episodes in simulation → ONE tagged Lance commit."""

from __future__ import annotations

from prefect import flow
from prefect.runtime import flow_run

from flows import artifacts
from flows.models import CollectResult, SimCollectParams
from flows.runtime import claim_run
from tasks.caching import bind, code_version
from tasks.materialise import commit_episodes
from tasks.sim import collect_expert


@flow(name="sim-collect", persist_result=False)
def sim_collect(params: SimCollectParams) -> CollectResult:
    claim_run()
    episodes = bind(collect_expert, params.results)(
        params.task, params.robot, params.n, params.seed, params.points, params.camera_size
    )
    written = commit_episodes(
        params.results,
        params.out,
        episodes,
        tag=params.tag,
        default_tag=f"sim-{params.task}-{params.robot}-n{params.n}-s{params.seed}",
        lineage={"flow": "sim-collect", "code_version": code_version(collect_expert)},
        flow_run_id=str(flow_run.id),
    ).result
    ids = [e.meta.episode_id for e in episodes]
    artifacts.summary(
        "sim-collect-summary",
        f"Collected {len(ids)} expert episodes into {params.out}@{written.frames_version}",
        {"task": params.task, "robot": params.robot, "tag": written.tag, "written": written.episodes_written},
    )
    return CollectResult(
        flow_run_id=str(flow_run.id),
        dataset=params.out,
        version=written.frames_version,
        tag=written.tag,
        episode_ids=ids,
        sessions=[],
        written=written.episodes_written,
    )
