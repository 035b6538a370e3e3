"""The ``pipeline`` flow, the README's main job: sessions → ingest → generate → materialise [→ train →
evaluate].

With no sessions given it makes the bundled example (3 handheld kiwi demos) under ``work_dir/sessions``
and generates with the Kiwi protocol's wrist-camera spec (rest static, VAO on; one spec per demo, written
to ``work_dir/specs``); with sessions, ``spec`` is applied to all of them. The ingested episodes go to
the ``recorded`` dataset (default ``work_dir/recorded``), the generated ones to ``out`` (default
``work_dir``): two datasets, since their clouds differ in points per frame.
"""

from __future__ import annotations

from pathlib import Path

from prefect import flow

from flows.collect import collect
from flows.generate import generate
from flows.models import (
    CollectParams,
    GenerateParams,
    PipelineParams,
    PipelineResult,
    TrainEvalParams,
)
from flows.runtime import claim_run, task_runner
from flows.train_eval import train_eval
from storage.location import absolute
from tasks.caching import bind
from tasks.example import example_spec, make_example_sessions
from tasks.policy import train_config
from tasks.specs import spec_for, write_spec


@flow(name="pipeline", persist_result=False)
def pipeline(params: PipelineParams) -> PipelineResult:
    claim_run()
    work = params.work_dir.resolve()
    dataset, recorded = absolute(params.dataset), absolute(params.recorded_dataset)
    if params.sessions is None:
        made = bind(make_example_sessions, params.results)(str(work / "sessions"), params.n_demos)
        sessions = [Path(p) for p in made]
    else:
        sessions = [s.resolve() for s in params.sessions]
    collected = collect(CollectParams(sessions=sessions, out=recorded, results=params.results))
    if params.sessions is None:
        specs = [
            write_spec(example_spec(s, recorded, eid), work / "specs" / f"{s.name}.yaml")
            for s, eid in zip(sessions, collected.episode_ids, strict=True)
        ]
    else:
        if params.spec is None:
            raise ValueError("pipeline: spec: required when sessions are given")
        specs = [
            write_spec(spec_for(params.spec, recorded, collected.episode_ids), work / "specs" / "spec.yaml")
        ]
    runner = task_runner(params.runner, params.address, params.workers)
    generated = generate.with_options(task_runner=runner)(
        GenerateParams(specs=specs, out=dataset, results=params.results)
    )
    trained = None
    if params.train is not None or params.evaluate is not None:
        cfg = None
        if params.train is not None:
            t = params.train
            cfg = train_config(
                f"{dataset}@{generated.tag}",
                work / "policy",
                t.policy,
                t.preset,
                steps=t.steps,
                batch_size=t.batch_size,
                seed=t.seed,
            )
        trained = train_eval(TrainEvalParams(train=cfg, evaluate=params.evaluate, results=params.results))
    return PipelineResult(collected=collected, generated=generated, trained=trained)
