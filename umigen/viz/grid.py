"""The box-picking picture: a frame's points seen from above (x, y) and from the side (x, z), both
orthographic, on a labelled metric grid, so an object's box corners can be read off in the base frame."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from umigen.viz.palette import BACKGROUND, INK
from umigen.viz.render import font

GRID_COLOUR = (200, 200, 200)
AXES = {"top": (0, 1, "x", "y"), "side": (0, 2, "x", "z")}


def grid_step_m(span_m: float) -> float:
    """A round grid spacing giving at most 12 lines over ``span_m``."""
    for step in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0):
        if span_m / step <= 12:
            return step
    return 2.0


def _projection(a: np.ndarray, b: np.ndarray, width: int, height: int, margin: int):
    """Axis ranges and the metres → pixels map of an orthographic panel (b up the image)."""
    lo = np.array([np.percentile(a, 0.5), np.percentile(b, 0.5)])
    hi = np.array([np.percentile(a, 99.5), np.percentile(b, 99.5)])
    pad = 0.05 * (hi - lo).max() + 1e-3
    lo, hi = lo - pad, hi + pad
    scale = min((width - 2 * margin) / (hi[0] - lo[0]), (height - 2 * margin) / (hi[1] - lo[1]))

    def to_px(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return margin + (x - lo[0]) * scale, height - margin - (y - lo[1]) * scale

    return lo, hi, to_px


def grid_panel(
    xyz: np.ndarray,
    rgb: np.ndarray,
    which: str,
    width: int = 560,
    height: int = 480,
    step_m: float | None = None,
) -> Image.Image:
    """``which``: ``top`` (x right, y up) or ``side`` (x right, z up); points (M, 3) with colours (M, 3)
    uint8, nearest to the viewer on top (highest z above, lowest y at the side)."""
    i, j, name_a, name_b = AXES[which]
    margin = 44
    lo, hi, to_px = _projection(xyz[:, i], xyz[:, j], width, height, margin)
    image = Image.new("RGB", (width, height), BACKGROUND)
    draw = ImageDraw.Draw(image)
    step = step_m or grid_step_m(float((hi - lo).max()))
    small = font(11)
    for axis in (0, 1):
        for value in np.arange(np.ceil(lo[axis] / step) * step, hi[axis], step):
            if axis == 0:
                x = float(to_px(np.array(value), np.array(lo[1]))[0])
                draw.line([(x, margin), (x, height - margin)], fill=GRID_COLOUR)
                draw.text((x - 14, height - margin + 4), f"{value:+.2f}", fill=INK, font=small)
            else:
                y = float(to_px(np.array(lo[0]), np.array(value))[1])
                draw.line([(margin, y), (width - margin, y)], fill=GRID_COLOUR)
                draw.text((2, y - 6), f"{value:+.2f}", fill=INK, font=small)
    depth = xyz[:, 2] if which == "top" else -xyz[:, 1]
    order = np.argsort(depth)  # drawn last = nearest the viewer
    u, v = to_px(xyz[order, i], xyz[order, j])
    pixels = np.asarray(image).copy()
    ui, vi = np.round(u).astype(int), np.round(v).astype(int)
    for du in (-1, 0, 1):
        for dv in (-1, 0, 1):
            ok = (ui + du >= 0) & (ui + du < width) & (vi + dv >= 0) & (vi + dv < height)
            pixels[vi[ok] + dv, ui[ok] + du] = rgb[order][ok]
    image = Image.fromarray(pixels)
    draw = ImageDraw.Draw(image)
    draw.text(
        (margin, 8),
        f"{which}: {name_a} to the right, {name_b} up (m), grid {step:g} m, base frame",
        fill=INK,
        font=font(13),
    )
    return image


def box_picking_figure(xyz: np.ndarray, rgb: np.ndarray, title: str) -> Image.Image:
    """Top and side grids side by side, with ``title`` above."""
    top, side = grid_panel(xyz, rgb, "top"), grid_panel(xyz, rgb, "side")
    figure = Image.new("RGB", (top.width + side.width, top.height + 24), BACKGROUND)
    figure.paste(top, (0, 24))
    figure.paste(side, (top.width, 24))
    ImageDraw.Draw(figure).text((8, 4), title, fill=INK, font=font(14))
    return figure
