"""The ``umigen`` command: every verb runs a flow (``data`` verbs read or edit a dataset directly).

Prefect and the heavy modules are imported inside the commands, so ``umigen --help`` and the ``data``
verbs stay fast. Bad input prints one line ``error: <file>: <field>: <message>`` and exits 2, before
anything is written.
"""

from __future__ import annotations

import atexit
import os
import sys
from pathlib import Path
from typing import Annotated, Literal

import typer

from flows import cli_data, field_cli
from flows.cli_support import Progress, Results, Session, Verbose, user_errors
from flows.cli_support import names as _names
from flows.cli_viz import viz_app
from flows.experiment import experiment_app
from schemas.policy import policy_names

POLICY_CHOICES = " | ".join(policy_names())
"""The registered policies (``schemas.policy.POLICIES``), as --policy's help lists them."""

app = typer.Typer(
    help="UMIGen: handheld sessions → calibrated episodes → generated demos (DemoGen + VAO) → Lance datasets"
    " → 3D diffusion policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
data_app = typer.Typer(
    help="Inspect and edit datasets: versions, tags, show, diff, query, lineage, export, import, restore, "
    "check.",
    no_args_is_help=True,
)
sim_app = typer.Typer(help="Simulation: scripted-expert episodes.", no_args_is_help=True)
policy_app = typer.Typer(help="Trained policies: export for inference.", no_args_is_help=True)
cache_app = typer.Typer(help="Cached task results: clean.", no_args_is_help=True)
app.add_typer(data_app, name="data")
app.add_typer(sim_app, name="sim")
app.add_typer(policy_app, name="policy")
app.add_typer(cache_app, name="cache")
app.add_typer(experiment_app, name="experiment")
app.add_typer(viz_app, name="viz")
cli_data.register(data_app)

Out = Annotated[str, typer.Option("--out", "-o", help="dataset URI: a folder or s3://bucket/prefix")]
Tag = Annotated[str | None, typer.Option(help="readable name of the resulting dataset version")]
Runner = Annotated[str, typer.Option(help="task runner of the fan-out: thread | dask")]
Address = Annotated[
    str | None, typer.Option(help="Dask scheduler address (with --runner dask; default: local cluster)")
]
Workers = Annotated[
    int | None, typer.Option(help="threads / local Dask worker processes (default: CPU count)")
]


def _runner_kind(runner: str) -> Literal["thread", "dask"]:
    from schemas.errors import InputError

    if runner == "thread" or runner == "dask":
        return runner
    raise InputError("<command line>", "--runner", f"expected thread or dask, got {runner!r}")


def _runner(runner: str, address: str | None, workers: int | None):
    from flows.runtime import task_runner
    from schemas.errors import InputError

    _runner_kind(runner)
    if workers is not None and workers < 1:
        raise InputError("<command line>", "--workers", f"expected at least 1, got {workers}")
    return task_runner(runner, address, workers)


@app.command()
def ingest(
    sessions: Annotated[
        list[Path], typer.Argument(help="session folder(s) or a RealSense .bag (docs/session.md)")
    ],
    out: Out,
    calibration: Annotated[
        Path | None, typer.Option(help="calibration.yaml (default: each session's own)")
    ] = None,
    gripper: Annotated[Path | None, typer.Option(help="a .bag's gripper.csv (timestamp_s,width_m)")] = None,
    trim: Annotated[bool, typer.Option(help="a .bag: keep the frames the poses and gripper cover")] = False,
    tag: Tag = None,
    points: Annotated[int, typer.Option(help="points per frame")] = 4096,
    voxel_m: Annotated[float, typer.Option(help="voxel size of the thinning before FPS (m)")] = 0.004,
    events: Annotated[bool, typer.Option(help="emit umigen.session.collected per session")] = True,
    allow_unhealthy: Annotated[
        bool, typer.Option(help="ingest sessions whose health check (umigen check) fails")
    ] = False,
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """Ingest session folder(s) or a RealSense bag: check their health, calibrate to episodes and
    materialise them as one dataset version. A bag becomes the session folder <bag stem>.session beside
    it."""
    session = Session(verbose)
    with user_errors():
        from tasks.bag import sessions_of
        from tasks.checks import check_dataset_uri, check_distinct, check_session, check_tag_free

        sessions = sessions_of(sessions, gripper, trim)
        check_dataset_uri(out)
        check_tag_free(out, tag)
        check_distinct(sessions, [check_session(s, calibration) for s in sessions], "session_id")
        from flows.collect import collect
        from flows.models import CollectParams

        params = CollectParams(
            sessions=sessions,
            out=out,
            calibration=calibration,
            tag=tag,
            points=points,
            voxel_m=voxel_m,
            emit_events=events,
            allow_unhealthy=allow_unhealthy,
            results=results,
        )
        from tasks.ingest import warm_up

        warm_up()
        session.ready()
        with Progress().shown():
            r = collect(params)
    for note in r.notes:
        typer.echo(f"note: {note}", err=True)
    typer.echo(f"{r.dataset}@{r.version} (tag {r.tag}): {', '.join(r.episode_ids)} ({r.written} written)")


@app.command()
def annotate(
    spec: Annotated[Path, typer.Argument(help="generation spec, YAML (docs/spec.md)")],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="annotation file to write (JSON; a spec's annotation: {file})")
    ],
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """Write the annotation generation would use (stages and boxes, automatic or from the spec) as an
    editable file."""
    session = Session(verbose)
    with user_errors():
        from tasks.checks import check_file_out, check_spec

        check_spec(spec)
        check_file_out(out)
        from flows.annotate import annotate as annotate_flow
        from flows.models import AnnotateParams

        params = AnnotateParams(spec=spec, out=out, results=results)
        session.ready()
        r = annotate_flow(params)
    typer.echo(f"{r.path}: {r.episodes} episodes annotated")


@app.command()
def generate(
    specs: Annotated[list[Path], typer.Argument(help="generation spec(s), YAML (docs/spec.md)")],
    out: Out,
    runner: Runner = "thread",
    address: Address = None,
    workers: Workers = None,
    tag: Tag = None,
    min_episodes_per_task: Annotated[
        int, typer.Option(help="group small placements into tasks of this size")
    ] = 8,
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """Generate demos from spec(s) and materialise them as one tagged dataset version."""
    session = Session(verbose)
    with user_errors():
        from tasks.checks import (
            check_dataset_uri,
            check_distinct,
            check_points,
            check_spec,
            check_tag_free,
        )

        check_dataset_uri(out)
        check_tag_free(out, tag)
        check_distinct(specs, [check_spec(s) for s in specs], "name")  # name + source name the ids
        check_points(out, specs)
        from flows.generate import generate as generate_flow
        from flows.models import GenerateParams

        params = GenerateParams(
            specs=specs, out=out, tag=tag, min_episodes_per_task=min_episodes_per_task, results=results
        )
        flow = generate_flow.with_options(task_runner=_runner(runner, address, workers))
        from tasks.generate import warm_up

        warm_up(specs)
        session.ready()
        with Progress().shown():
            r = flow(params)
    typer.echo(
        f"{r.dataset}@{r.version} (tag {r.tag}): {r.episodes} episodes, {r.written} written, "
        f"{r.unchanged} unchanged, {r.deleted} deleted; {r.branches - r.cached_branches} of {r.branches} "
        f"branches computed; the version holds {r.holds()}"
    )


@app.command()
def train(
    dataset: Annotated[str, typer.Option(help="URI, URI@<version> or URI@<tag>")],
    out: Annotated[Path, typer.Option("--out", "-o", help="checkpoint folder")],
    policy: Annotated[str, typer.Option(help=POLICY_CHOICES)] = "dp3",
    obs: Annotated[str, typer.Option(help="camera whose cloud the policy sees: wrist | front")] = "wrist",
    frame: Annotated[
        str | None, typer.Option(help="frame of the cloud: base | cam (default: dp3 base, idp3 cam)")
    ] = None,
    preset: Annotated[str, typer.Option(help="policy preset: cpu | published")] = "cpu",
    steps: int = 3000,
    batch_size: int = 128,
    lr: Annotated[float, typer.Option(help="peak learning rate (AdamW, cosine decay)")] = 1e-4,
    device: Annotated[str, typer.Option(help="cpu | cuda | cuda:N")] = "cpu",
    seed: int = 42,
    resume: Annotated[
        bool, typer.Option(help="continue the run in --out (its dataset version and config must match)")
    ] = False,
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """Train a 3D diffusion policy (umigen.policy) on a dataset version. An --out that holds
    checkpoints is refused unless --resume continues the same run."""
    from tasks.optional import require

    # glibc tuned for DP3's activations: faster CPU steps (docs/performance.md)
    require("umigen.policy.runtime", "reexec_with_malloc_tuning", "policy")()
    session = Session(verbose)
    with user_errors():
        from flows.models import TrainEvalParams
        from flows.train_eval import train_eval
        from tasks.checks import check_dataset_ref
        from tasks.policy import check_out_dir, train_config

        check_dataset_ref(dataset)
        cfg = train_config(
            dataset,
            out,
            policy,
            preset,
            obs=obs,
            frame=frame,
            lr=lr,
            steps=steps,
            batch_size=batch_size,
            seed=seed,
            device=device,
            resume=resume,
            progress=sys.stderr.isatty(),
        )
        check_out_dir(cfg)
        session.ready()
        r = train_eval(TrainEvalParams(train=cfg, results=results))
    typer.echo(f"checkpoint: {r.checkpoint}")


@app.command("eval")
def evaluate(
    checkpoint: Annotated[Path, typer.Option(help="checkpoint folder")],
    task: Annotated[list[str], typer.Option(help="sim task(s): comma-separated or repeated")],
    robots: Annotated[
        list[str], typer.Option("--robots", "--robot", help="robot arm(s): comma-separated or repeated")
    ],
    trials: Annotated[int, typer.Option(help="seeded trials per task × robot (× placement)")] = 30,
    seed: int = 0,
    workers: Workers = None,
    camera_size: int = 84,
    placements: Annotated[
        str | None,
        typer.Option(
            help="trials at these xy (base frame, m) of the task's placed object: a grid file (YAML/JSON "
            "'points: [[x, y], ...]') or 'x,y;x,y'; each inside the task's workspace (docs/experiments.md)"
        ),
    ] = None,
    placement_radius: Annotated[
        float, typer.Option(help="each trial places the object uniformly within ± this of its point (m)")
    ] = 0.015,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="folder to write eval_report.json and .md into")
    ] = None,
    video: Annotated[
        Path | None, typer.Option(help="folder to write one rollout video (MP4) per trial into")
    ] = None,
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """Evaluate a checkpoint in simulation: success counts per task × robot (× placement)."""
    session = Session(verbose)
    with user_errors():
        if not checkpoint.is_dir():
            raise FileNotFoundError(2, "checkpoint folder not found", str(checkpoint))
        from flows.models import EvalParams, TrainEvalParams
        from flows.train_eval import train_eval
        from tasks.checks import check_placements, check_sim_choices

        check_sim_choices(_names(task), _names(robots))
        ev = EvalParams(
            tasks=_names(task),
            robots=_names(robots),
            trials=trials,
            seed=seed,
            camera_size=camera_size,
            workers=workers,
            placements=check_placements(_names(task), placements, placement_radius),
            out=out,
            video=video,
        )
        session.ready()
        with Progress().shown():
            r = train_eval(TrainEvalParams(checkpoint=checkpoint, evaluate=ev, results=results))
    typer.echo(r.report_markdown)
    if out is not None:
        typer.echo(f"report: {out / 'eval_report.json'}, {out / 'eval_report.md'}")


@sim_app.command("collect")
def sim_collect(
    task: Annotated[str, typer.Option(help="sim task")],
    robot: Annotated[str, typer.Option(help="robot arm")],
    n: Annotated[int, typer.Option("--episodes", "-n", help="successful episodes to keep")],
    out: Out,
    seed: int = 0,
    points: int = 1024,
    camera_size: int = 84,
    tag: Tag = None,
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """Collect scripted-expert episodes in simulation into a dataset version."""
    session = Session(verbose)
    with user_errors():
        from flows.models import SimCollectParams
        from flows.sim import sim_collect as flow
        from tasks.checks import check_dataset_uri, check_sim_choices, check_tag_free

        check_sim_choices([task], [robot], robot_flag="--robot")
        check_dataset_uri(out)
        check_tag_free(out, tag)
        params = SimCollectParams(
            task=task,
            robot=robot,
            n=n,
            out=out,
            seed=seed,
            points=points,
            camera_size=camera_size,
            tag=tag,
            results=results,
        )
        session.ready()
        with Progress().shown():
            r = flow(params)
    typer.echo(f"{r.dataset}@{r.version} (tag {r.tag}): {len(r.episode_ids)} episodes ({r.written} written)")


@policy_app.command("export")
def policy_export(
    checkpoint: Annotated[Path, typer.Argument(help="a training run's --out, or one of its checkpoints")],
    out: Annotated[Path, typer.Option("--out", "-o", help="folder to write (what umigen eval loads)")],
) -> None:
    """Export a checkpoint for inference: its config and EMA weights, without the training state
    (optimizer moments and raw weights)."""
    with user_errors():
        from tasks.optional import require

        source = require("umigen.policy.checkpoint", "resolve_checkpoint", "policy")(checkpoint)
        written = require("umigen.policy.checkpoint", "export_pretrained", "policy")(checkpoint, out)

    def mb(folder: Path) -> float:
        return sum(f.stat().st_size for f in folder.rglob("*") if f.is_file()) / 1e6

    typer.echo(
        f"{written}: {mb(written):.1f} MB (the checkpoint {source.parent}: {mb(source.parent):.1f} MB)"
    )


@cache_app.command("clean")
def cache_clean(results: Results = None) -> None:
    """Remove every cached task result (the next runs compute again; datasets are left alone)."""
    from tasks.caching import clean, results_dir

    done = clean(results)
    typer.echo(
        f"{results_dir(results)}: {done.results} results and {done.keys} records removed, "
        f"{done.bytes / 1e6:.1f} MB freed"
    )


@app.command()
def pipeline(
    sessions: Annotated[
        list[Path] | None,
        typer.Option("--session", help="session folder (repeat); default: the bundled example"),
    ] = None,
    spec: Annotated[
        Path | None, typer.Option(help="spec applied to the given sessions (source replaced)")
    ] = None,
    work_dir: Annotated[Path, typer.Option(help="example sessions, specs, checkpoints")] = Path(
        "runs/example"
    ),
    out: Annotated[
        str | None, typer.Option("--out", "-o", help="generated dataset (default: --work-dir)")
    ] = None,
    recorded: Annotated[
        str | None, typer.Option(help="dataset of the ingested sessions (default: <work-dir>/recorded)")
    ] = None,
    n_demos: Annotated[int, typer.Option(help="example demos to make")] = 3,
    runner: Runner = "thread",
    address: Address = None,
    workers: Workers = None,
    train: Annotated[bool, typer.Option(help="also train a policy on the generated version")] = False,
    policy: Annotated[str, typer.Option(help=f"{POLICY_CHOICES} (with --train)")] = "dp3",
    steps: Annotated[int, typer.Option(help="training steps (with --train)")] = 3000,
    evaluate: Annotated[bool, typer.Option(help="also evaluate the trained policy")] = False,
    task: Annotated[list[str] | None, typer.Option(help="sim task to evaluate on (repeat)")] = None,
    robot: Annotated[list[str] | None, typer.Option(help="robot arm to evaluate on (repeat)")] = None,
    trials: int = 30,
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """End to end: example (or given) sessions → ingest → generate → materialise [→ train → eval]."""
    session = Session(verbose)
    with user_errors():
        from flows.models import EvalParams, PipelineParams, TrainSettings
        from flows.pipeline import pipeline as flow
        from schemas.errors import InputError
        from tasks.checks import check_sim_choices, check_template

        if sessions and spec is None:
            raise InputError("<command line>", "--spec", "required with --session")
        if spec is not None and not sessions:
            raise InputError(
                "<command line>", "--spec", "only with --session (example sessions make their own)"
            )
        if spec is not None:
            check_template(spec)
        evaluation = None
        if evaluate:
            if not (task and robot):
                raise InputError("<command line>", "--task/--robot", "required with --evaluate")
            check_sim_choices(task, robot, robot_flag="--robot")
            evaluation = EvalParams(tasks=task, robots=robot, trials=trials)
        _runner(runner, address, workers)
        params = PipelineParams(
            sessions=sessions or None,
            spec=spec,
            work_dir=work_dir,
            out=out,
            recorded=recorded,
            n_demos=n_demos,
            runner=_runner_kind(runner),
            address=address,
            workers=workers,
            train=TrainSettings(policy=policy, steps=steps) if train else None,
            evaluate=evaluation,
            results=results,
        )
        session.ready()
        with Progress().shown():
            r = flow(params)
    g = r.generated
    typer.echo(f"collected: {r.collected.dataset}@{r.collected.version} (tag {r.collected.tag})")
    typer.echo(
        f"generated: {g.dataset}@{g.version} (tag {g.tag}): {g.episodes} episodes, {g.written} written; "
        f"the version holds {g.holds()}"
    )
    if r.trained is not None:
        typer.echo(f"checkpoint: {r.trained.checkpoint}")
        if r.trained.report_markdown:
            typer.echo(r.trained.report_markdown)


@app.command()
def serve(
    spec: Annotated[
        Path, typer.Argument(help="spec template: its source is replaced by the dataset's recordings")
    ],
    recorded: Annotated[str, typer.Option(help="dataset the sessions are collected into")],
    out: Annotated[str, typer.Option("--out", "-o", help="dataset the regeneration writes")],
    cron: Annotated[str, typer.Option(help="schedule of the regeneration ('' = none)")] = "0 3 * * *",
    inbox: Annotated[Path | None, typer.Option(help="watch this folder for new session folders")] = None,
    calibration: Annotated[
        Path | None, typer.Option(help="calibration for inbox sessions without one")
    ] = None,
    pool: Annotated[
        str | None, typer.Option(help="register on this process work pool and run its worker")
    ] = None,
    results: Results = None,
    verbose: Verbose = False,
) -> None:
    """Serve the deployments: regeneration on each collected session and on a cron schedule.

    Needs a running Prefect server (PREFECT_API_URL): the events that trigger a run come from other
    processes ('umigen ingest', the inbox watcher)."""
    with user_errors():
        import os

        from flows.runtime import configure_prefect
        from schemas.errors import InputError
        from storage.location import absolute
        from tasks.checks import check_calibration, check_cron, check_dataset_uri, check_template

        configure_prefect(verbose)
        if not os.environ.get("PREFECT_API_URL"):
            raise InputError(
                "$PREFECT_API_URL", "<unset>", "serve needs a running Prefect server (prefect server start)"
            )
        check_template(spec)
        check_calibration(calibration)
        check_cron(cron)
        check_dataset_uri(recorded, "--recorded")
        check_dataset_uri(out)
        if inbox is not None and not inbox.is_dir():
            raise InputError(inbox, "--inbox", "folder not found")
        from deploy.serve import serve as run

        recorded, out = absolute(recorded), absolute(out)
        results = results.resolve() if results else None
        run(spec.resolve(), recorded, out, cron or None, inbox, calibration, results, pool)


@data_app.command("versions")
def data_versions(uri: Annotated[str, typer.Argument(help="dataset URI")]) -> None:
    """List the versions of a dataset: version, time, frame rows, tags, lineage."""
    with user_errors(ValueError):
        from storage import list_versions

        for v in list_versions(uri):
            tags = ",".join(v.tags) or "-"
            lineage = " ".join(f"{k}={val}" for k, val in sorted(v.lineage.items()) if k != "episodes")
            state = "" if v.complete else "\tincomplete (frames without their episodes: never read)"
            typer.echo(
                f"{v.version}\t{v.timestamp:%Y-%m-%d %H:%M:%S}\t{v.frame_rows} rows\t{tags}\t{lineage}{state}"
            )


@data_app.command("tags")
def data_tags(uri: Annotated[str, typer.Argument(help="dataset URI")]) -> None:
    """List the tags of a dataset and the versions they name."""
    with user_errors(ValueError):
        from storage import list_tags

        for name, version in list_tags(uri).items():
            typer.echo(f"{name}\t{version}")


@data_app.command("show")
def data_show(ref: Annotated[str, typer.Argument(help="URI, URI@<version> or URI@<tag>")]) -> None:
    """Show the episodes of a dataset version (id, length, generated, source, placement, perturbation)."""
    with user_errors(ValueError):
        from storage.read import DatasetRef, open_version

        parsed = DatasetRef.parse(ref)
        version = open_version(parsed)
        if version.newer is not None:
            typer.echo(
                f"warning: {parsed.uri}: version {version.newer} holds frames without their episodes "
                f"(a writer was killed or is still writing): showing version {version.number}",
                err=True,
            )
        eps = version.episodes.to_table(
            columns=[
                "episode_id",
                "length",
                "generated",
                "source_episode_id",
                "placement_id",
                "perturbation_id",
            ]
        )
        frames = version.frames
        typer.echo(f"{parsed.uri}@{frames.version}: {eps.num_rows} episodes, {frames.count_rows()} frames")
        for row in eps.to_pylist():
            lineage = (
                f"from {row['source_episode_id']} p{row['placement_id']} q{row['perturbation_id']}"
                if row["generated"]
                else "recorded"
            )
            typer.echo(f"{row['episode_id']}\t{row['length']} frames\t{lineage}")


@data_app.command("diff")
def data_diff(
    uri: Annotated[str, typer.Argument(help="dataset URI")],
    a: Annotated[str, typer.Argument(help="version number or tag")],
    b: Annotated[str, typer.Argument(help="version number or tag")],
) -> None:
    """Episodes added, removed and changed between two versions."""
    with user_errors(ValueError):
        from storage import diff_versions
        from storage.read import DatasetRef

        d = diff_versions(uri, DatasetRef.parse(f"{uri}@{a}").version, DatasetRef.parse(f"{uri}@{b}").version)
        for eid in d.added:
            typer.echo(f"+ {eid}")
        for eid in d.removed:
            typer.echo(f"- {eid}")
        for eid, fields in d.changed.items():
            typer.echo(f"~ {eid}\t{','.join(fields)}")


@data_app.command("restore")
def data_restore(
    uri: Annotated[str, typer.Argument(help="dataset URI")],
    version: Annotated[str, typer.Argument(help="version number or tag to make the latest again")],
) -> None:
    """Make an older version the latest again (a new commit; nothing is deleted)."""
    with user_errors(ValueError):
        from storage import restore_version
        from storage.read import DatasetRef

        new = restore_version(uri, DatasetRef.parse(f"{uri}@{version}").version)
    typer.echo(f"{uri}@{new}")


field_cli.register(app)


@data_app.command("check")
def data_check(
    uri: Annotated[str, typer.Argument(help="dataset URI")],
    repair: Annotated[bool, typer.Option(help="fix what is found (holding the writer lease)")] = False,
) -> None:
    """Find duplicate (episode_id, frame) keys, episodes whose frames do not match their length and
    frames committed without their episodes; with --repair, fix them. Exits 1 while any is left."""
    with user_errors(ValueError):
        from storage.check import check_dataset, repair_dataset

        if repair:
            done = repair_dataset(uri)
            lines, left = done.lines(), bool(done.left)
        else:
            found = check_dataset(uri)
            lines, left = found.lines() or [f"ok: version {found.latest}"], not found.ok
    for line in lines:
        typer.echo(line)
    if left:
        raise typer.Exit(1)


def main() -> None:
    """Run the command; then, after every exit hook (Prefect's flushes and the temporary server's stop
    included), end the process without tearing the interpreter down: freeing the generated arrays and
    Lance's and Prefect's runtimes took 0.5–0.9 s of every command here, with nothing left to write."""
    status = {"code": 1}
    atexit.register(_exit_now, status)  # registered first, so it runs after every other exit hook
    try:
        app()
    except SystemExit as done:
        status["code"] = done.code if isinstance(done.code, int) else (0 if done.code is None else 1)
        raise


def _exit_now(status: dict[str, int]) -> None:
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status["code"])


if __name__ == "__main__":
    main()
