"""``umigen viz``: pictures of episodes, box picking, evaluation heatmaps (headless; docs/viz.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from flows.cli_support import user_errors

viz_app = typer.Typer(
    help="Pictures, headless: an episode (source vs generated with VAO) as PNG/GIF/MP4, .rrd or .ply; "
    "box picking on a grid; success heatmaps. See docs/viz.md.",
    no_args_is_help=True,
)
Ref = Annotated[str, typer.Argument(help="dataset: URI, URI@<version> or URI@<tag>")]
EpisodeId = Annotated[str, typer.Option("--episode", "-e", help="episode id (umigen data show lists them)")]


def _echo(written) -> None:
    for line in written.lines:
        typer.echo(line)


@viz_app.command("episode")
def viz_episode(
    ref: Ref,
    episode: EpisodeId,
    out: Annotated[Path, typer.Option("--out", "-o", help="picture: .png, or .gif/.mp4 for a video")],
    frame: Annotated[
        list[int] | None,
        typer.Option(help="frame of a .png (default: the middle one); repeat it to stack several"),
    ] = None,
    step: Annotated[int, typer.Option(help="every step-th frame in a video")] = 1,
    spec: Annotated[
        Path | None, typer.Option(help="spec to colour segments by (default: a generated episode's own)")
    ] = None,
    rerun: Annotated[Path | None, typer.Option(help="also write a rerun recording (.rrd)")] = None,
    ply: Annotated[Path | None, typer.Option(help="also write the frame's points as .ply")] = None,
) -> None:
    """Render an episode: a generated one beside its source frame, segments coloured, VAO's removed
    points grey, boxes, camera frustum, stages and gripper on a timeline."""
    with user_errors(ValueError):
        from tasks.viz import episode_scene, write_episode_pictures

        _echo(write_episode_pictures(episode_scene(ref, episode, spec), out, frame, step, ply, rerun))


@viz_app.command("boxes")
def viz_boxes(
    ref: Ref,
    episode: EpisodeId,
    out: Annotated[Path, typer.Option("--out", "-o", help="picture to write (.png)")],
    frame: Annotated[int, typer.Option(help="frame to show (boxes are over the first)")] = 0,
) -> None:
    """Pick object boxes: the frame from above (x, y) and the side (x, z) on a metric grid, base frame;
    read each object's [[x0, y0, z0], [x1, y1, z1]] off it for the spec's objects[].bbox."""
    with user_errors(ValueError):
        from tasks.viz import write_box_picking

        _echo(write_box_picking(ref, episode, out, frame))


@viz_app.command("report")
def viz_report(
    report: Annotated[Path, typer.Argument(help="eval_report.json written by umigen eval")],
    out: Annotated[Path, typer.Option("--out", "-o", help="picture to write (.png)")],
) -> None:
    """Success heatmap of an evaluation report: tasks × robots, rate and counts in each cell."""
    with user_errors(ValueError):
        from tasks.viz import write_heatmap

        _echo(write_heatmap(report, out))
