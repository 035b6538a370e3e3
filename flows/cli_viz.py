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
OutFile = Annotated[
    Path, typer.Option("--out", "-o", help="picture to write: .png, or .gif/.mp4 for a video")
]


def _parent(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


@viz_app.command("episode")
def viz_episode(
    ref: Ref,
    episode: EpisodeId,
    out: OutFile,
    frame: Annotated[int | None, typer.Option(help="frame of a .png (default: the middle one)")] = None,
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
        from schemas.errors import InputError
        from tasks.viz import episode_scene
        from umigen.viz.video import VIDEO_SUFFIXES, write_video

        if step < 1:
            raise InputError("<command line>", "--step", "must be at least 1")
        scene = episode_scene(ref, episode, spec)
        t = scene.length // 2 if frame is None else frame
        if not 0 <= t < scene.length:
            raise InputError("<command line>", "--frame", f"{t} outside 0..{scene.length - 1}")
        suffix = out.suffix.lower()
        if suffix not in (".png", *VIDEO_SUFFIXES):
            raise InputError(out, "--out", f"expected .png, .gif or .mp4, got {suffix or 'no suffix'}")
        frames = list(range(0, scene.length, step))
        view = scene.view([frames[0], t, frames[-1]])
        if suffix == ".png":
            scene.figure(t, view).save(_parent(out))
        else:
            write_video(_parent(out), [scene.figure(f, view) for f in frames], scene.fps / step)
        typer.echo(
            f"{out}: {scene.title}, " + (f"frame {t}" if suffix == ".png" else f"{len(frames)} frames")
        )
        if ply is not None:
            from umigen.viz.files import write_ply

            last = scene.layers(t)[-1]
            write_ply(_parent(ply), last.points, last.colours)
            typer.echo(f"{ply}: frame {t}, {len(last.points)} points")
        if rerun is not None:
            from umigen.viz.files import write_rerun

            write_rerun(
                _parent(rerun),
                [scene.layers(f)[-1] for f in frames],
                scene.timeline,
                scene.fps / step,
                episode,
            )
            typer.echo(f"{rerun}: {len(frames)} frames (open with: rerun {rerun})")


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
        from schemas.errors import InputError
        from storage import read_episode
        from umigen.viz.grid import box_picking_figure

        try:
            ep = read_episode(ref, episode)
        except KeyError as err:
            raise InputError(ref, "--episode", str(err.args[0]).rsplit(": ", 1)[-1]) from None
        if not 0 <= frame < ep.length:
            raise InputError("<command line>", "--frame", f"{frame} outside 0..{ep.length - 1}")
        m = int(ep.point_count[frame])
        xyz, rgb = ep.point_cloud[frame, :m, :3], ep.point_cloud[frame, :m, 3:].clip(0, 255).astype("uint8")
        box_picking_figure(xyz, rgb, f"{episode} frame {frame}: base frame, metres").save(_parent(out))
        lo, hi = xyz.min(axis=0), xyz.max(axis=0)
        ranges = "  ".join(f"{a} {lo[i]:+.3f}..{hi[i]:+.3f}" for i, a in enumerate("xyz"))
        typer.echo(f"{out}: {m} points, {ranges} m")


@viz_app.command("report")
def viz_report(
    report: Annotated[Path, typer.Argument(help="eval_report.json written by umigen eval")],
    out: Annotated[Path, typer.Option("--out", "-o", help="picture to write (.png)")],
) -> None:
    """Success heatmap of an evaluation report: tasks × robots, rate and counts in each cell."""
    with user_errors(ValueError):
        from pydantic import ValidationError

        from schemas.errors import InputError
        from schemas.policy import EvalReport
        from umigen.viz.heatmap import success_heatmap

        if not report.is_file():
            raise InputError(report, "<file>", "evaluation report not found")
        try:
            parsed = EvalReport.model_validate_json(report.read_text())
        except ValidationError as err:
            raise InputError.from_validation(report, err) from None
        success_heatmap(parsed, f"{parsed.policy}: {parsed.checkpoint}").save(_parent(out))
        typer.echo(f"{out}: {len(parsed.tasks)} tasks × {len(parsed.robots)} robots")
