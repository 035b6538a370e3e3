"""``umigen data export|import|query|lineage``: other tools' formats, questions, where data came from
(docs/datasets.md, docs/interop.md)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from flows.cli_support import user_errors

Ref = Annotated[str, typer.Argument(help="dataset: URI, URI@<version> or URI@<tag>")]
Format = Annotated[str, typer.Option(help="lerobot (LeRobot dataset v3) | dp3-zarr (DP3 / DemoGen)")]


def data_export(
    ref: Ref,
    out_arg: Annotated[Path | None, typer.Argument(metavar="[OUT]", help="same as --out")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="folder to write")] = None,
    format: Format = "dp3-zarr",
    frame: Annotated[str, typer.Option(help="frame of the clouds: base | cam")] = "base",
    episode: Annotated[list[str] | None, typer.Option(help="episode id (repeat; default: all)")] = None,
    fps: Annotated[int, typer.Option(help="frame rate a LeRobot dataset declares")] = 10,
) -> None:
    """Export a dataset version as a LeRobot v3 dataset or a DP3 zarr, in the base or camera frame,
    with the source version and spec hashes written beside the data."""
    with user_errors(ValueError):
        from schemas.errors import InputError
        from tasks.export import export_dataset

        target = out or out_arg
        if target is None:
            raise InputError("<command line>", "--out", "required: the folder to write")
        path, n = export_dataset(ref, target, format, frame, episode or None, fps)
    typer.echo(f"{path} ({format}, {frame} frame): {n} episodes")


def data_import(
    path: Annotated[Path, typer.Argument(help="LeRobot v3 dataset folder or DP3 zarr")],
    out: Annotated[str, typer.Option("--out", "-o", help="dataset URI to write into")],
    format: Format = "lerobot",
    tag: Annotated[str | None, typer.Option(help="readable name of the resulting version")] = None,
) -> None:
    """Import a LeRobot v3 dataset or a DP3 zarr as one dataset version (episodes exported by UMIGen
    get their ids and metadata back)."""
    with user_errors(ValueError):
        from tasks.checks import check_dataset_uri, check_tag_free
        from tasks.export import import_dataset

        check_dataset_uri(out)
        check_tag_free(out, tag)
        written, n = import_dataset(path, format, out, tag)
    version = f"{out}@{written.frames_version} (tag {written.tag})"
    typer.echo(f"{version}: {n} episodes ({written.episodes_written} written)")


def data_query(
    ref: Ref,
    where: Annotated[
        str | None, typer.Option(help='SQL filter, e.g. "generated AND placement_id = 3"')
    ] = None,
    columns: Annotated[
        str | None, typer.Option(help="comma-separated columns (default: readable ones)")
    ] = None,
    frames: Annotated[bool, typer.Option(help="query the frames table (one row per frame)")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="print a JSON list of rows")] = False,
) -> None:
    """Episodes (or frames) of a version that match a SQL filter; columns in docs/datasets.md."""
    with user_errors(ValueError):
        from storage.query import query

        wanted = [c.strip() for c in columns.split(",") if c.strip()] if columns else None
        table = query(ref, where, wanted, frames)
    rows = table.to_pylist()
    if as_json:
        typer.echo(json.dumps(rows, default=str))
        return
    typer.echo("\t".join(table.column_names))
    for row in rows:
        typer.echo("\t".join("" if v is None else str(v) for v in row.values()))
    typer.echo(f"({len(rows)} rows)", err=True)


def data_lineage(
    target: Annotated[str, typer.Argument(help="checkpoint folder, or dataset URI[@version|@tag]")],
    as_json: Annotated[bool, typer.Option("--json", help="print the lineage as JSON")] = False,
) -> None:
    """Where a policy or a dataset version came from: dataset versions, specs, generated versions,
    sessions and calibration files, with hashes and versions at each step."""
    with user_errors(ValueError):
        from tasks.lineage import lineage

        step = lineage(target)
    typer.echo(json.dumps(step.to_json(), indent=2, default=str) if as_json else "\n".join(step.lines()))


def register(data_app: typer.Typer) -> None:
    data_app.command("export")(data_export)
    data_app.command("import")(data_import)
    data_app.command("query")(data_query)
    data_app.command("lineage")(data_lineage)
