"""The ``experiment-spatial`` flow: spatial generalisation of policies trained on generated wrist demos,
with and without VAO (the paper's Fig. 7 protocol, in simulation), one task per run, resumable.

Stages, each a cached task (or a flow of them), so a re-run after an interruption redoes none that
finished: (1) collect the scripted-expert Panda sources at the config's source placements (one tagged
version of ``<work>/<task>/sources``); (2) generate from them twice through the ``generate`` flow, VAO
on and off (the placed object at each evaluated point, absolute, and the 3 × 3 grid around it;
``rest: static``, wrist camera): ``<work>/<task>/vao_on`` and ``vao_off``; (3) collect the oracle: one
expert demo per generated placement (``<work>/<task>/oracle``); (4) train W-DP3 on each of the four
datasets (the cached ``train`` task; a checkpoint every ``checkpoint_every`` steps, from which an
interrupted training resumes); (5) evaluate each policy at every point (trials within the radius) and
at random over the region, and the VAO-on policy on the other arms at the points; (6) replay some
generated episodes of each generated dataset for its observation fidelity; (7) write the report
(``spatial_<task>.json``, ``.md``, ``.png``). Each stage is logged as it starts and ends, and a progress
artifact on the flow run follows the stages.
"""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow
from prefect.futures import PrefectFuture
from prefect.runtime import flow_run

from flows import artifacts
from flows.generate import generate
from flows.models import GenerateParams, SpatialParams, SpatialResult
from flows.runtime import claim_run
from flows.tables import say, shown
from schemas.placement import Placement
from schemas.policy import EvalReport
from schemas.spatial import (
    POLICIES,
    ArmPoint,
    ArmResult,
    DatasetInfo,
    PointResult,
    RandomResult,
    SpatialConfig,
    SpatialReport,
    StageTime,
)
from tasks import spatial, tables
from tasks.caching import bind, code_version
from tasks.materialise import commit_episodes
from tasks.policy import dataset_fingerprint, evaluate_policy, train_config, train_policy, training_minutes
from tasks.sim import collect_at

STAGES = 7


class Stages:
    """Wall time, a log line at its start and end, and a progress artifact advanced per stage."""

    def __init__(self, task_name: str) -> None:
        self.task, self.times = task_name, []
        self.progress = artifacts.FanoutProgress(
            artifacts.key("spatial", task_name, "stages"), STAGES, f"{task_name}: stages of the experiment"
        )
        self._stage, self._began = "", 0.0

    def start(self, stage: str) -> None:
        self._stage, self._began = stage, time.perf_counter()
        say(f"{self.task} {stage}: started")

    def end(self, note: str = "") -> None:
        minutes = (time.perf_counter() - self._began) / 60
        self.times.append(StageTime(stage=self._stage, minutes=minutes))
        self.progress.advance()
        say(f"{self.task} {self._stage}: {note or 'done'} ({60 * minutes:.1f} s)")


def _collect(
    params: SpatialParams, what: str, xy: list[tuple[float, float]], seed: int
) -> tuple[str, list, bool]:
    """Expert demos at ``xy`` as one tagged version of ``<work>/<task>/<what>``: (URI@version, the
    episodes, whether collection and commit were both cached)."""
    config = params.config
    uri = str(params.work_dir.resolve() / config.task / what)
    state = bind(collect_at, params.results)(
        config.task,
        spatial.TRAINED_ON,
        spatial.exact(xy),
        seed,
        config.cloud_points,
        placements_label=f"{what}-{len(xy)}",
        return_state=True,
    )
    episodes = state.result()
    commit = commit_episodes(
        params.results,
        uri,
        episodes,
        default_tag=f"spatial-{what}-{len(episodes)}",
        lineage={"flow": "experiment-spatial", "code_version": code_version(collect_at)},
        flow_run_id=str(flow_run.id),
    )
    cached = state.name == "Cached" and commit.cached
    return f"{uri}@{commit.result.frames_version}", episodes, cached


def _generate(params: SpatialParams, sources_ref: str, sources: list, vao: str) -> tuple[str, int, str]:
    """The generated dataset ``<work>/<task>/vao_<vao>``: (URI@version, episodes, what was cached)."""
    config = params.config
    work = params.work_dir.resolve() / config.task
    uri = sources_ref.rpartition("@")[0]
    specs = spatial.write_specs(sources, uri, config, vao, work / "specs" / f"vao-{vao}")
    r = generate(
        GenerateParams(specs=specs, out=str(work / f"vao_{vao}"), results=params.results, pictures=False)
    )
    commit = "cached" if r.commit_cached else "written"
    note = f"{r.cached_branches}/{r.branches} branches cached, commit {commit}"
    return f"{r.dataset}@{r.version}", r.episodes, note


def _train(params: SpatialParams, name: str, dataset: str) -> PrefectFuture[Path]:
    t = params.config.train
    fp = dataset_fingerprint(dataset)
    cfg = train_config(
        dataset,
        params.work_dir.resolve()
        / params.config.task
        / "train"
        / f"{name}-{fp[:8]}-s{t.steps}-b{t.batch_size}",
        "dp3",
        t.preset,
        obs="wrist",
        frame="base",
        steps=t.steps,
        batch_size=t.batch_size,
        seed=t.seed,
        num_threads=t.threads,
        checkpoint_every=t.checkpoint_every,
        log_every=t.log_every,
        device=t.device,
        progress=False,
    )
    return bind(train_policy, params.results).submit(cfg, fp, isolated=t.lanes > 1)


def _evaluate(
    params: SpatialParams, checkpoint: Path, robots: list[str], trials: int, placements: list[Placement]
) -> EvalReport:
    c = params.config
    return bind(evaluate_policy, params.results)(
        checkpoint, [c.task], robots, trials, c.seed, workers=c.evaluation.workers, placements=placements
    )


def _results(
    config: SpatialConfig, evals: dict[str, tuple[EvalReport, EvalReport | None]], arms: EvalReport | None
) -> tuple[list[PointResult], RandomResult, dict[str, ArmResult]]:
    at = spatial.point_placements(config)
    points = [
        PointResult(
            xy=p.xy,
            **{
                k: spatial.counts(report.cell(config.task, spatial.TRAINED_ON, p))
                for k, (report, _) in evals.items()
            },
        )
        for p in at
    ]
    random = RandomResult(
        **{k: spatial.counts(rnd.cells[0]) for k, (_, rnd) in evals.items() if rnd is not None}
    )
    arm_results: dict[str, ArmResult] = {}
    if arms is not None:
        for arm in config.evaluation.arms:
            cells = [(p.xy, spatial.counts(arms.cell(config.task, arm, p))) for p in at]
            arm_results[arm] = ArmResult(points=[ArmPoint(xy=xy, **c.model_dump()) for xy, c in cells])
    return points, random, arm_results


@flow(name="experiment-spatial", persist_result=False)
def spatial_flow(params: SpatialParams) -> SpatialResult:
    """The experiment of ``params.config`` (module docstring); returns the report's paths."""
    claim_run()
    config, began = params.config, time.perf_counter()
    stages = Stages(config.task)

    stages.start("sources")
    sources_ref, sources, cached = _collect(params, "sources", config.sources, config.seed)
    stages.end(f"{len(sources)} episodes, {sources_ref}, {'cached' if cached else 'collected'}")

    stages.start("generate")
    generated = {}
    for vao in ("on", "off"):
        ref, n, note = _generate(params, sources_ref, sources, vao)
        generated[f"vao_{vao}"] = (ref, n)
        say(f"{config.task} generate vao {vao}: {n} episodes, {ref}, {note}")
    stages.end()

    stages.start("oracle")
    oracle_ref, oracle, cached = _collect(params, "oracle", spatial.oracle_xy(config), config.seed + 1)
    stages.end(f"{len(oracle)} episodes, {oracle_ref}, {'cached' if cached else 'collected'}")

    datasets = {**generated, "source_only": (sources_ref, len(sources)), "oracle": (oracle_ref, len(oracle))}
    stages.start("train")
    checkpoints = {}
    lanes = config.train.lanes
    for wave in (POLICIES[i : i + lanes] for i in range(0, len(POLICIES), lanes)):
        futures = {name: _train(params, name, datasets[name][0]) for name in wave}
        for name, future in futures.items():
            checkpoints[name], state = future.result(), future.state
            how = state.name or state.type.value
            say(f"{config.task} train {name}: {shown(str(checkpoints[name]))} ({how.lower()})")
    stages.end()

    stages.start("evaluate")
    evals: dict[str, tuple[EvalReport, EvalReport | None]] = {}
    e = config.evaluation
    for name in POLICIES:
        at_points = _evaluate(
            params, checkpoints[name], [spatial.TRAINED_ON], e.trials, spatial.point_placements(config)
        )
        rnd = None
        if e.random_trials:
            rnd = _evaluate(
                params,
                checkpoints[name],
                [spatial.TRAINED_ON],
                e.random_trials,
                [spatial.region_placement(config.task)],
            )
        evals[name] = (at_points, rnd)
        ok, n = sum(c.successes for c in at_points.cells), sum(c.trials for c in at_points.cells)
        say(f"{config.task} evaluate {name}: {ok}/{n} at the points")
    arms = None
    if e.arms:
        arms = _evaluate(
            params, checkpoints["vao_on"], list(e.arms), e.trials, spatial.point_placements(config)
        )
    stages.end()

    stages.start("fidelity")
    sources_uri = sources_ref
    fidelity = {
        name: bind(spatial.dataset_fidelity, params.results)(
            ref, sources_uri, config.fidelity_episodes, config.seed
        )
        if config.fidelity_episodes
        else None
        for name, (ref, _) in generated.items()
    }
    stages.end()

    stages.start("report")
    points, random, arm_results = _results(config, evals, arms)
    region = spatial.region_of(config.task)
    report = SpatialReport(
        task=config.task,
        region={"xy_min": region.xy_min, "xy_max": region.xy_max},
        placed_object=region.object,
        sources=config.sources,
        points=points,
        random=random,
        arms=arm_results,
        datasets={
            name: DatasetInfo(dataset=shown(ref), episodes=n, fidelity=fidelity.get(name))
            for name, (ref, n) in datasets.items()
        },
        config=config,
        commands=params.commands,
        commit=spatial.commit(),
        machine=params.machine or tables.machine_description(config.train.device),
        wall_minutes=[*stages.times, StageTime(stage="all", minutes=(time.perf_counter() - began) / 60)],
        train_minutes={name: training_minutes(path) for name, path in checkpoints.items()},
        finished=tables.now_utc(),
    )
    written = spatial.write_report(report, params.out.resolve())
    stages.end()
    artifacts.markdown(
        artifacts.key("spatial", config.task, "report"),
        written[1].read_text(),
        f"{config.task}: spatial generalisation, VAO on vs off",
    )
    say(f"{config.task} report: {', '.join(shown(str(p)) for p in written)}")
    return SpatialResult(json_path=str(written[0]), markdown=str(written[1]), heatmap=str(written[2]))
