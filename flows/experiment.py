"""The ``umigen experiment`` commands: the paper's experiments, each one resumable flow of the cached
tasks, re-run until every result is in.

- ``tables``: Tables 1 and 2, the simulation benchmark (``flows.tables``)
- ``spatial``: spatial generalisation with and without VAO, the paper's Fig. 7 (``flows.spatial``)

An experiment's command lives here and its flow in its own module; Prefect and the heavy modules are
imported inside the commands, so ``umigen --help`` stays fast.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from flows.cli_support import Results, Session, Verbose, names, user_errors

experiment_app = typer.Typer(
    help="The paper's experiments, resumable: re-run a command to carry on where it stopped.",
    no_args_is_help=True,
)


@experiment_app.command("tables")
def tables(
    tasks: Annotated[
        list[str] | None, typer.Option("--tasks", "--task", help="sim tasks, comma-separated or repeated")
    ] = None,
    configs: Annotated[
        list[str] | None, typer.Option("--configs", "--config", help="W-DP3, G-DP3, W-IDP3 (Table 1)")
    ] = None,
    arms: Annotated[
        list[str] | None,
        typer.Option(help="Table 2's arms besides the Panda ('none': Table 1 only; default: all)"),
    ] = None,
    demos: Annotated[int | None, typer.Option(help="demos per task (default: the paper's)")] = None,
    steps: Annotated[int, typer.Option(help="training steps of every policy")] = 2500,
    batch_size: int = 64,
    preset: Annotated[str, typer.Option(help="policy preset: cpu | published")] = "cpu",
    trials: Annotated[int, typer.Option(help="seeded evaluation trials per cell")] = 30,
    seed: Annotated[int, typer.Option(help="evaluation seed")] = 0,
    threads: Annotated[int, typer.Option(help="torch threads of each training")] = 1,
    workers: Annotated[int, typer.Option(help="evaluation processes")] = 1,
    checkpoint_every: Annotated[int, typer.Option(help="training checkpoints (resume points)")] = 500,
    device: Annotated[str, typer.Option(help="cpu | cuda | cuda:N")] = "cpu",
    machine: Annotated[str | None, typer.Option(help="where it runs, as the tables say it")] = None,
    work_dir: Annotated[Path, typer.Option(help="datasets and checkpoints")] = Path("runs/tables"),
    out: Annotated[Path, typer.Option("--out", "-o", help="folder of tables.json, tables.md")] = Path(
        "docs/results"
    ),
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """The paper's Tables 1 and 2: collect, train and evaluate each cell, writing it to --out at once;
    a re-run skips the cells already there."""
    from tasks.optional import require

    # glibc tuned for DP3's activations: faster CPU steps (docs/performance.md)
    require("umigen.policy.runtime", "reexec_with_malloc_tuning", "policy")()
    session = Session(verbose)
    with user_errors():
        from flows.models import TablesParams
        from flows.tables import tables_flow

        chosen = {
            "tasks": names(tasks) if tasks else None,
            "configs": names(configs) if configs else None,
            "arms": [a for a in names(arms) if a != "none"] if arms else None,
        }
        params = TablesParams.model_validate(
            {k: v for k, v in chosen.items() if v is not None}
            | {
                "demos": demos,
                "preset": preset,
                "steps": steps,
                "batch_size": batch_size,
                "trials": trials,
                "seed": seed,
                "threads": threads,
                "workers": workers,
                "checkpoint_every": checkpoint_every,
                "device": device,
                "machine": machine,
                "work_dir": work_dir,
                "out": out,
                "results": results,
            }
        )
        session.ready()
        r = tables_flow(params)
    typer.echo(f"{r.markdown}: {len(r.recorded)} cells recorded, {len(r.skipped)} already there")
    for key, reason in r.failed.items():
        typer.echo(f"failed: {key}: {reason}", err=True)
    if r.failed:
        sys.exit(1)


@experiment_app.command("spatial")
def spatial(
    task: Annotated[str, typer.Option(help="sim task: Lift | PickPlaceCan | CloseDrawer")],
    config: Annotated[
        Path | None, typer.Option(help="experiment config (default: experiments/spatial/<task>.yaml)")
    ] = None,
    steps: Annotated[
        int | None, typer.Option(help="training steps of every policy (default: the config's)")
    ] = None,
    device: Annotated[str | None, typer.Option(help="cpu | cuda | cuda:N (default: the config's)")] = None,
    workers: Annotated[int | None, typer.Option(help="evaluation processes (default: the config's)")] = None,
    machine: Annotated[str | None, typer.Option(help="where it runs, as the report says it")] = None,
    work_dir: Annotated[Path, typer.Option(help="datasets, specs and checkpoints")] = Path("runs/spatial"),
    out: Annotated[Path, typer.Option("--out", "-o", help="folder of spatial_<task>.{json,md,png}")] = Path(
        "docs/results"
    ),
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """Spatial generalisation on one task, VAO on vs off (docs/experiments.md): collect sources →
    generate ×2 → collect the oracle → train ×4 → evaluate → report; a re-run redoes no finished stage
    and resumes an interrupted training from its last checkpoint."""
    from tasks.optional import require

    require("umigen.policy.runtime", "reexec_with_malloc_tuning", "policy")()
    session = Session(verbose)
    with user_errors():
        from flows.models import SpatialParams
        from flows.spatial import spatial_flow
        from tasks.spatial import config_path, read_config

        cfg = read_config(config_path(task, config), task)
        train = {k: v for k, v in {"steps": steps, "device": device}.items() if v is not None}
        cfg = cfg.model_copy(
            update={
                "train": cfg.train.model_copy(update=train),
                "evaluation": cfg.evaluation.model_copy(
                    update={"workers": workers or cfg.evaluation.workers}
                ),
            }
        )
        params = SpatialParams(
            config=type(cfg).model_validate(cfg.model_dump()),
            work_dir=work_dir,
            out=out,
            machine=machine,
            commands=["umigen " + " ".join(sys.argv[1:])],
            results=results,
        )
        session.ready()
        r = spatial_flow(params)
    typer.echo(f"{r.markdown}, {r.json_path}, {r.heatmap}")
