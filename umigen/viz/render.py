"""Panels (one frame's layers seen from a view), a timeline strip, and figures of panels side by side."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from umigen.viz.canvas import View, fitted_view, splat
from umigen.viz.layers import FrameLayers, Timeline
from umigen.viz.palette import BACKGROUND, FRUSTUM, INK, REMOVED

TIMELINE_PX = 56
TITLE_PX = 22


def font(size: int = 14) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _lines(draw: ImageDraw.ImageDraw, view: View, segments: np.ndarray, colour, width: int = 2) -> None:
    """Draw base-frame segments (S, 2, 3); those with an end behind the view camera are skipped."""
    uv, z = view.project(segments.reshape(-1, 3))
    uv, z = uv.reshape(-1, 2, 2), z.reshape(-1, 2)
    for (a, b), za in zip(uv, z, strict=True):
        if (za > 1e-6).all() and np.isfinite(a).all() and np.isfinite(b).all():
            draw.line([tuple(a), tuple(b)], fill=tuple(colour), width=width)


def render_panel(layers: FrameLayers, view: View, radius_px: int = 2) -> Image.Image:
    """One frame: removed points grey, then the kept points by colour, boxes and the frustum on top."""
    pixels = np.full((view.height, view.width, 3), BACKGROUND, dtype=np.uint8)
    if len(layers.removed):
        grey = np.broadcast_to(np.array(REMOVED, dtype=np.uint8), layers.removed.shape)
        splat(pixels, view, layers.removed, grey, radius_px)
    splat(pixels, view, layers.points, layers.colours, radius_px)
    image = Image.fromarray(pixels)
    draw = ImageDraw.Draw(image)
    for box in layers.boxes:
        _lines(draw, view, box.edges(), box.colour)
    if layers.frustum is not None:
        _lines(draw, view, layers.frustum, FRUSTUM)
    if layers.title:
        draw.text((6, 4), layers.title, fill=INK, font=font())
    return image


def render_timeline(timeline: Timeline, frame: int, width: int) -> Image.Image:
    """A strip: stage bars along the episode, the gripper opening as a curve, the current frame marked."""
    image = Image.new("RGB", (width, TIMELINE_PX), BACKGROUND)
    draw = ImageDraw.Draw(image)
    margin, top, bar = 8, 6, 18
    span = max(timeline.length, 1)

    def x(t: float) -> float:
        return margin + (width - 2 * margin) * t / span

    for s in timeline.stages:
        draw.rectangle([x(s.start), top, x(s.end) - 1, top + bar], fill=s.colour)
        draw.text((x(s.start) + 3, top + 3), s.label, fill=INK, font=font(11))
    if timeline.gripper is not None and len(timeline.gripper) > 1:
        g = timeline.gripper
        lo, hi = float(np.min(g)), float(np.max(g))
        scale = (hi - lo) or 1.0
        base, h = top + bar + 28, 22
        pts = [(x(t + 0.5), base - h * (g[t] - lo) / scale) for t in range(len(g))]
        draw.line(pts, fill=INK, width=2)
        draw.text((margin, base - h - 2), "gripper", fill=INK, font=font(10))
    draw.line([(x(frame + 0.5), 0), (x(frame + 0.5), TIMELINE_PX)], fill=FRUSTUM, width=2)
    return image


def render_figure(
    panels: list[FrameLayers],
    frame: int,
    timeline: Timeline | None = None,
    size: tuple[int, int] = (480, 360),
    views: list[View] | None = None,
) -> Image.Image:
    """Panels side by side (each ``size`` = width × height, all seen from one fitted view unless
    ``views`` are given), the timeline beneath them when given."""
    w, h = size
    if views is None:
        view = fitted_view(np.concatenate([p.extent_points() for p in panels]), w, h)
        views = [view] * len(panels)
    tiles = [render_panel(p, v) for p, v in zip(panels, views, strict=True)]
    total_h = h + (TIMELINE_PX if timeline is not None else 0)
    figure = Image.new("RGB", (w * len(tiles), total_h), BACKGROUND)
    for i, tile in enumerate(tiles):
        figure.paste(tile, (i * w, 0))
    if timeline is not None:
        figure.paste(render_timeline(timeline, frame, w * len(tiles)), (0, h))
    return figure
