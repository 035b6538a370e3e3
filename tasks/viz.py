"""Pictures of a dataset's episodes (``umigen viz``, and the flows' artifacts): read the episode, find
the spec that made it (or was given), and lay out its frames for ``umigen.viz``.

A generated episode is shown beside its source frame: the source coloured by segment with its object
boxes, the generated frame's points coloured by the segment they came from, what VAO removed in grey,
the placed boxes and the camera frustum; beneath, the stages and the gripper opening over time.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

from schemas.episode import Episode
from schemas.errors import InputError
from storage import list_versions, read_episode
from storage.read import DatasetRef
from umigen.viz import FrameLayers, Timeline, render_figure
from umigen.viz.canvas import View, fitted_view
from umigen.viz.episode_view import episode_frame, timeline, variant_frame

DEFAULT_FPS = 10.0
PANEL_SIZE = (480, 360)


@dataclasses.dataclass(frozen=True)
class EpisodeScene:
    """What the pictures of one episode show: panels per frame (one, or source and generated), the
    timeline and the frame rate."""

    title: str
    length: int
    fps: float
    timeline: Timeline
    panels: Callable[[int], list[FrameLayers]]

    def layers(self, t: int) -> list[FrameLayers]:
        return self.panels(t)

    def view(self, frames: list[int]) -> View:
        """One view fitting ``frames``' points, so a video's camera does not jump."""
        pts = np.concatenate([p.extent_points() for t in frames for p in self.layers(t)])
        return fitted_view(pts, *PANEL_SIZE)

    def figure(self, t: int, view: View) -> Image.Image:
        panels = self.layers(t)
        return render_figure(panels, t, self.timeline, PANEL_SIZE, [view] * len(panels))


def frame_rate(ep: Episode) -> float:
    """Frames per second from the episode's timestamps (median step), else ``DEFAULT_FPS``."""
    if ep.timestamp_s is None or ep.length < 2:
        return DEFAULT_FPS
    step = float(np.median(np.diff(ep.timestamp_s)))
    return 1.0 / step if step > 0 else DEFAULT_FPS


def specs_of(ref: str) -> list[Path]:
    """Spec files named by the lineage of the dataset's versions up to ``ref``'s, newest first (those
    still on disk)."""
    parsed = DatasetRef.parse(ref)
    out: list[Path] = []
    for v in reversed(list_versions(parsed.uri)):
        if isinstance(parsed.version, int) and v.version > parsed.version:
            continue
        for path in json.loads(v.lineage.get("specs", "[]")):
            if Path(path).is_file() and Path(path) not in out:
                out.append(Path(path))
    return out


def _spec_for(ref: str, ep: Episode, spec: Path | None) -> Path | None:
    """The given spec, or the lineage's spec whose name prefixes a generated episode's id and whose
    sources hold its source (several specs may share a name, one per source)."""
    if spec is not None or not ep.meta.lineage.generated:
        return spec
    from umigen.generation.job import read_spec

    source = ep.meta.lineage.source_episode_id
    for path in specs_of(ref):
        found = read_spec(path)
        listed = found.source.episodes
        if ep.meta.episode_id.startswith(f"{found.name}-{source}-") and (listed is None or source in listed):
            return path
    return None


def episode_scene(ref: str, episode_id: str, spec: Path | None = None) -> EpisodeScene:
    """The scene of ``episode_id`` in dataset version ``ref``; with a spec (given, or found in the
    lineage for a generated episode) coloured by segment, else by the cloud's own colours."""
    try:
        ep = read_episode(ref, episode_id)
    except KeyError as err:
        raise InputError(ref, "--episode", str(err.args[0]).rsplit(": ", 1)[-1]) from None
    spec_path = _spec_for(ref, ep, spec)
    fps = frame_rate(ep)
    if spec_path is None:
        return EpisodeScene(
            episode_id, ep.length, fps, timeline(ep), lambda t: [episode_frame(ep, t, title=episode_id)]
        )
    from tasks.generate import load_job
    from umigen.viz import generation_view as gv

    job = load_job(spec_path)
    lin = ep.meta.lineage
    source_id = lin.source_episode_id if lin.generated else episode_id
    if source_id is None:
        raise InputError(ref, "lineage.source_episode_id", f"generated episode {episode_id} names no source")
    try:
        i = gv.source_index(job, source_id)
    except KeyError as err:
        raise InputError(spec_path, "source", str(err.args[0])) from None
    src = job.sources[i].episode
    labels = gv.source_labels(job, i)
    boxes = gv.object_boxes(job, i)
    line = timeline(src, job.annotations[i])
    src_title = f"source {src.meta.episode_id}"
    if not lin.generated:
        return EpisodeScene(
            episode_id, ep.length, fps, line, lambda t: [episode_frame(ep, t, labels, boxes, src_title)]
        )
    if lin.placement_id is None or lin.perturbation_id is None:
        raise InputError(ref, "lineage.placement_id", f"generated episode {episode_id} names no placement")
    moved = gv.variant_points(job, i, lin.placement_id, lin.perturbation_id)
    placed = gv.object_boxes(job, i, ep.meta.placement)
    gen_title = f"{episode_id}" + (" (grey: removed by VAO)" if lin.vao else "")

    def panels(t: int) -> list[FrameLayers]:
        return [
            episode_frame(src, t, labels, boxes, src_title),
            variant_frame(
                moved.xyz, moved.labels, moved.real, moved.visible, ep, t, moved.T_base_cam, placed, gen_title
            ),
        ]

    return EpisodeScene(episode_id, min(ep.length, src.length), fps, line, panels)


@dataclasses.dataclass(frozen=True)
class Written:
    """What a ``write_*`` call wrote: each file and a line saying what it holds."""

    lines: list[str]


def _parent(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_episode_pictures(
    scene: EpisodeScene,
    out: Path,
    frames: list[int] | None = None,
    step: int = 1,
    ply: Path | None = None,
    rerun: Path | None = None,
) -> Written:
    """``out`` (.png: the figures of ``frames`` top to bottom in one view, default the middle frame;
    .gif/.mp4: every ``step``-th frame), and optionally the first shown frame's last panel as ``ply``
    and every ``step``-th frame as a rerun ``rerun`` file. Missing parent folders are created."""
    from umigen.viz.files import write_ply, write_rerun
    from umigen.viz.video import VIDEO_SUFFIXES, write_video

    if step < 1:
        raise InputError("<command line>", "--step", "must be at least 1")
    shown = frames or [scene.length // 2]
    bad = [t for t in shown if not 0 <= t < scene.length]
    if bad:
        raise InputError("<command line>", "--frame", f"{bad[0]} outside 0..{scene.length - 1}")
    suffix = out.suffix.lower()
    if suffix not in (".png", *VIDEO_SUFFIXES):
        raise InputError(out, "--out", f"expected .png, .gif or .mp4, got {suffix or 'no suffix'}")
    every = list(range(0, scene.length, step))
    if suffix == ".png":
        view = scene.view(shown)
        stacked([scene.figure(t, view) for t in shown]).save(_parent(out))
        lines = [f"{out}: {scene.title}, frame{'s' * (len(shown) > 1)} {', '.join(map(str, shown))}"]
    else:
        view = scene.view([every[0], shown[0], every[-1]])  # one view for every frame: the camera holds still
        write_video(_parent(out), [scene.figure(f, view) for f in every], scene.fps / step)
        lines = [f"{out}: {scene.title}, {len(every)} frames"]
    if ply is not None:
        last = scene.layers(shown[0])[-1]
        write_ply(_parent(ply), last.points, last.colours)
        lines.append(f"{ply}: frame {shown[0]}, {len(last.points)} points")
    if rerun is not None:
        layers = [scene.layers(f)[-1] for f in every]
        write_rerun(_parent(rerun), layers, scene.timeline, scene.fps / step, scene.title)
        lines.append(f"{rerun}: {len(every)} frames (open with: rerun {rerun})")
    return Written(lines)


def stacked(figures: list[Image.Image]) -> Image.Image:
    """``figures`` one below the other, on white."""
    out = Image.new("RGB", (max(f.width for f in figures), sum(f.height for f in figures)), "white")
    y = 0
    for f in figures:
        out.paste(f, (0, y))
        y += f.height
    return out


def write_box_picking(ref: str, episode_id: str, out: Path, frame: int = 0) -> Written:
    """The box-picking grids of one frame (its own colours) to ``out``; the line gives the cloud's
    bounds on each axis."""
    from umigen.viz.grid import box_picking_figure

    try:
        ep = read_episode(ref, episode_id)
    except KeyError as err:
        raise InputError(ref, "--episode", str(err.args[0]).rsplit(": ", 1)[-1]) from None
    if not 0 <= frame < ep.length:
        raise InputError("<command line>", "--frame", f"{frame} outside 0..{ep.length - 1}")
    m = int(ep.point_count[frame])
    xyz, rgb = ep.point_cloud[frame, :m, :3], ep.point_cloud[frame, :m, 3:].clip(0, 255).astype(np.uint8)
    box_picking_figure(xyz, rgb, f"{episode_id} frame {frame}: base frame, metres").save(_parent(out))
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    ranges = "  ".join(f"{a} {lo[i]:+.3f}..{hi[i]:+.3f}" for i, a in enumerate("xyz"))
    return Written([f"{out}: {m} points, {ranges} m"])


def write_heatmap(report: Path, out: Path) -> Written:
    """The success heatmap of an ``eval_report.json``."""
    from pydantic import ValidationError

    from schemas.policy import EvalReport
    from umigen.viz.heatmap import success_heatmap

    if not report.is_file():
        raise InputError(report, "<file>", "evaluation report not found")
    try:
        parsed = EvalReport.model_validate_json(report.read_text())
    except ValidationError as err:
        raise InputError.from_validation(report, err) from None
    success_heatmap(parsed, f"{parsed.policy}: {parsed.checkpoint}").save(_parent(out))
    return Written([f"{out}: {len(parsed.tasks)} tasks × {len(parsed.robots)} robots"])


def png_bytes(image: Image.Image) -> bytes:
    import io

    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()


def episode_png(ref: str, episode_id: str, frame: int | None = None) -> bytes:
    """One frame's figure (default: the middle one) of ``episode_id`` as PNG bytes."""
    scene = episode_scene(ref, episode_id)
    t = scene.length // 2 if frame is None else frame
    return png_bytes(scene.figure(t, scene.view([t])))


def box_picking_png(ref: str, episode_id: str) -> bytes:
    """The box-picking grids of an episode's first frame as PNG bytes."""
    from umigen.viz.grid import box_picking_figure

    ep = read_episode(ref, episode_id)
    m = int(ep.point_count[0])
    rgb = ep.point_cloud[0, :m, 3:].clip(0, 255).astype(np.uint8)
    return png_bytes(
        box_picking_figure(ep.point_cloud[0, :m, :3], rgb, f"{episode_id} frame 0: base frame, metres")
    )
