"""The ``experiment-tables`` flow: the paper's Tables 1 and 2, cell by cell, resumable.

Per task, in ``params.tasks`` order: collect the scripted-expert Panda demonstrations (the ``sim-collect``
flow: one tagged version of the dataset ``<work_dir>/<task>``); then per configuration train (the cached
``train`` task; a checkpoint every ``checkpoint_every`` steps, so an interrupted training resumes from
its last one) and evaluate on the Panda (the cached ``evaluate`` task), writing the Table 1 cell at once
(``tasks.tables.record_cell``); right after the W-DP3 cell, the same policy on each other arm, one
Table 2 cell per arm. A cell recorded with the same settings is skipped, and a task none of whose cells
is left is not even collected, so re-running the command carries on where an interrupted run stopped.
A cell that fails is noted in the tables (``missing``) with its error, and the run goes on.

Runs of disjoint cells (other tasks, or other configurations of a task) may go on at once in separate
processes, one core each: they share the results files (written under a lock) and wait for each other's
collection of a task they both need.
"""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow

from flows.models import SimCollectParams, TablesParams, TablesResult
from flows.sim import sim_collect
from schemas.experiment import Cell, CellSettings, Table, TablesFile
from schemas.policy import EvalReport
from tasks import tables
from tasks.caching import bind
from tasks.policy import dataset_fingerprint, evaluate_policy, train_config, train_policy, training_minutes

Planned = tuple[Table, str]  # (table, column) of one task


def say(line: str) -> None:
    """One progress line on stdout (a run takes hours; its log is how one follows it)."""
    print(f"[{time.strftime('%H:%M:%S')}] {line}", flush=True)


def shown(path: str) -> str:
    """``path`` relative to the working directory when inside it (the tables are committed)."""
    return path.removeprefix(f"{Path.cwd()}/")


def settings(params: TablesParams, task_name: str) -> CellSettings:
    return CellSettings(
        demos=params.demos or tables.DEMOS[task_name],
        preset=params.preset,
        steps=params.steps,
        batch_size=params.batch_size,
        trials=params.trials,
        seed=params.seed,
    )


def planned(params: TablesParams, config: str) -> list[Planned]:
    """The cells one configuration fills: its Table 1 cell, and for W-DP3 Table 2's (Panda first)."""
    cells: list[Planned] = [("table1", config)]
    if config == tables.CROSS_ARM_CONFIG and params.arms:
        cells.extend(("table2", arm) for arm in (tables.TRAINED_ON, *params.arms))
    return cells


def _collect(params: TablesParams, task_name: str, demos: int, work: Path) -> str:
    """The task's demonstrations as ``URI@tag``; under a lock, so that a second run needing the same
    task waits, then finds the collection cached and the dataset written."""
    with tables.locked(work / f".{task_name}.collect.lock"):
        return _collect_unlocked(params, task_name, demos, work)


def _collect_unlocked(params: TablesParams, task_name: str, demos: int, work: Path) -> str:
    result = sim_collect(
        SimCollectParams(
            task=task_name,
            robot=tables.TRAINED_ON,
            n=demos,
            out=str(work / task_name),
            points=params.points,
            results=params.results,
        )
    )
    return f"{result.dataset}@{result.tag}"


def _evaluate(params: TablesParams, checkpoint: Path, task_name: str, arm: str) -> EvalReport:
    return bind(evaluate_policy, params.results)(
        checkpoint, [task_name], [arm], params.trials, params.seed, workers=params.workers
    )


def _config_cells(
    params: TablesParams, task_name: str, config: str, dataset: str, todo: list[Planned], work: Path
) -> list[str]:
    """Train ``config`` on ``dataset`` and fill its cells in ``todo``; returns the cells recorded."""
    policy, camera, frame = tables.CONFIGS[config]
    s = settings(params, task_name)
    cfg = train_config(
        dataset,
        work / task_name / f"{config}-n{s.demos}-s{s.steps}-b{s.batch_size}",
        policy,
        params.preset,
        obs=camera,
        frame=frame,
        steps=params.steps,
        batch_size=params.batch_size,
        seed=params.train_seed,
        num_threads=params.threads,
        checkpoint_every=params.checkpoint_every,
        log_every=100,
        device=params.device,
        progress=False,
    )
    say(f"{task_name} {config}: training {params.steps} steps ({cfg.out_dir})")
    checkpoint = bind(train_policy, params.results)(cfg, dataset_fingerprint(dataset))
    minutes = training_minutes(checkpoint)
    machine = params.machine or tables.machine_description(params.device)
    recorded = []
    for arm in dict.fromkeys(tables.TRAINED_ON if t == "table1" else c for t, c in todo):
        report = _evaluate(params, checkpoint, task_name, arm)
        result = report.cell(task_name, arm)
        cell = Cell(
            **s.model_dump(),
            successes=result.successes,
            policy=policy,
            camera=camera,
            frame=frame,
            train_minutes=minutes,
            machine=machine,
            checkpoint=shown(str(checkpoint)),
            dataset=shown(dataset),
            finished=tables.now_utc(),
        )
        for table, column in todo:
            if (table == "table1" and arm == tables.TRAINED_ON) or (table == "table2" and column == arm):
                tables.record_cell(params.out, table, task_name, column, cell)
                recorded.append(tables.cell_key(table, task_name, column))
                say(f"{tables.cell_key(table, task_name, column)}: {cell.successes}/{cell.trials}")
    return recorded


def _left(params: TablesParams, task_name: str, done: TablesFile) -> dict[str, list[Planned]]:
    """Per configuration, its cells not yet recorded with this run's settings."""
    s = settings(params, task_name)

    def recorded(table: Table, column: str) -> bool:
        cell = done.cell(table, task_name, column)
        return cell is not None and cell.settings == s

    return {c: [p for p in planned(params, c) if not recorded(*p)] for c in params.configs}


def _fail(params: TablesParams, task_name: str, keys: list[str], reason: str) -> dict[str, str]:
    """Note ``reason`` for the cells ``keys`` in the tables; returns them with it."""
    tables.record_missing(params.out, keys, reason, task_name)
    say(f"{task_name}: {reason}")
    return dict.fromkeys(keys, reason)


@flow(name="experiment-tables", persist_result=False)
def tables_flow(params: TablesParams) -> TablesResult:
    """Fill the cells of ``params`` that ``params.out/tables.json`` lacks (module docstring)."""
    params = params.model_copy(update={"out": params.out.resolve()})
    work = params.work_dir.resolve()
    recorded: list[str] = []
    skipped: list[str] = []
    failed: dict[str, str] = {}
    for task_name in params.tasks:
        left = _left(params, task_name, tables.read_tables(params.out))
        keys = {c: [tables.cell_key(t, task_name, col) for t, col in cells] for c, cells in left.items()}
        every = {c: [tables.cell_key(t, task_name, col) for t, col in planned(params, c)] for c in left}
        skipped += [k for c in left for k in every[c] if k not in keys[c]]
        if not any(left.values()):
            say(f"{task_name}: every cell recorded")
            continue
        demos = settings(params, task_name).demos
        try:
            say(f"{task_name}: collecting {demos} expert demos")
            dataset = _collect(params, task_name, demos, work)
        except Exception as err:  # an unattended run notes the failure and goes on
            reason = f"collection failed: {type(err).__name__}: {err}"
            failed |= _fail(params, task_name, [k for ks in keys.values() for k in ks], reason)
            continue
        for config, cells in left.items():
            if not cells:
                continue
            try:
                recorded += _config_cells(params, task_name, config, dataset, cells, work)
            except Exception as err:
                reason = f"{config} failed: {type(err).__name__}: {err}"
                failed |= _fail(params, task_name, [k for k in keys[config] if k not in recorded], reason)
    return TablesResult(
        recorded=recorded, skipped=skipped, failed=failed, markdown=str(params.out / tables.MD_FILE)
    )
