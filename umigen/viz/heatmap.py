"""Success heatmaps: an evaluation report as a task × robot grid (``success_heatmap``), and the spatial
experiment's evaluated points on the table, per policy (``spatial_heatmap``, the paper's Fig. 7)."""

from __future__ import annotations

from PIL import Image, ImageDraw

from schemas.policy import EvalReport
from umigen.viz.palette import BACKGROUND, INK
from umigen.viz.render import font

CELL_W, CELL_H, HEAD_W, HEAD_H = 120, 48, 170, 40


def rate_colour(rate: float) -> tuple[int, int, int]:
    """Red (0 %) through yellow (50 %) to green (100 %)."""
    r = max(0.0, min(1.0, rate))
    if r < 0.5:
        return (220, round(60 + 340 * r), 50)
    return (round(220 - 360 * (r - 0.5)), 230, 50 + round(40 * (r - 0.5)))


def success_heatmap(report: EvalReport, title: str = "success rate") -> Image.Image:
    tasks, robots = list(report.tasks), list(report.robots)
    image = Image.new("RGB", (HEAD_W + CELL_W * len(robots), HEAD_H + CELL_H * len(tasks) + 24), BACKGROUND)
    draw = ImageDraw.Draw(image)
    draw.text((8, 4), title, fill=INK, font=font(14))
    for c, robot in enumerate(robots):
        draw.text((HEAD_W + c * CELL_W + 8, 24 + 12), robot, fill=INK, font=font(13))
    for r, task in enumerate(tasks):
        y = 24 + HEAD_H + r * CELL_H
        draw.text((8, y + 16), task, fill=INK, font=font(13))
        for c, robot in enumerate(robots):
            cell = report.cell(task, robot)
            x = HEAD_W + c * CELL_W
            draw.rectangle([x + 2, y + 2, x + CELL_W - 2, y + CELL_H - 2], fill=rate_colour(cell.rate))
            draw.text((x + 10, y + 8), f"{100 * cell.rate:.0f}%", fill=INK, font=font(15))
            draw.text((x + 10, y + 28), f"{cell.successes}/{cell.trials}", fill=INK, font=font(11))
    return image


PANEL_PX, MARGIN_PX, DOT_PX = 300, 36, 19
NOT_RUN = (200, 200, 200)
Cell = tuple[tuple[float, float], tuple[int, int] | None]  # (xy, (successes, trials) or not run)


def spatial_heatmap(
    panels: dict[str, list[Cell]],
    region: tuple[tuple[float, float], tuple[float, float]],
    sources: list[tuple[float, float]],
    title: str,
) -> Image.Image:
    """The paper's Fig. 7: per policy (``panels``: title -> its evaluated points), the placement region
    seen from above (x up, away from the robot; y to the left, as the robot sees the table), each point
    a disc coloured by its success rate with the rate and counts, the source placements as crosses."""
    (x0, y0), (x1, y1) = region
    pad = 0.15 * max(x1 - x0, y1 - y0)
    span = max(x1 - x0, y1 - y0) + 2 * pad
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2

    def px(xy: tuple[float, float], left: int) -> tuple[float, float]:
        u = left + MARGIN_PX + PANEL_PX * (0.5 - (xy[1] - cy) / span)
        v = 30 + MARGIN_PX + PANEL_PX * (0.5 - (xy[0] - cx) / span)
        return u, v

    width = len(panels) * (PANEL_PX + 2 * MARGIN_PX)
    image = Image.new("RGB", (width, PANEL_PX + 2 * MARGIN_PX + 56), BACKGROUND)
    draw = ImageDraw.Draw(image)
    draw.text((8, 6), title, fill=INK, font=font(15))
    for k, (name, cells) in enumerate(panels.items()):
        left = k * (PANEL_PX + 2 * MARGIN_PX)
        (ua, va), (ub, vb) = px((x1, y1), left), px((x0, y0), left)
        draw.rectangle([ua, va, ub, vb], outline=INK, width=1)
        draw.text((left + MARGIN_PX, 30 + MARGIN_PX - 20), name, fill=INK, font=font(14))
        draw.text((ua, vb + 4), f"y: {y1:g} (left) to {y0:g} m (right)", fill=INK, font=font(10))
        draw.text(
            (ua, vb + 16), f"x: {x0:g} (bottom, the robot's side) to {x1:g} m (top)", fill=INK, font=font(10)
        )
        for sx, sy in sources:
            u, v = px((sx, sy), left)
            draw.line([u - 6, v - 6, u + 6, v + 6], fill=INK, width=2)
            draw.line([u - 6, v + 6, u + 6, v - 6], fill=INK, width=2)
        for xy, count in cells:
            u, v = px(xy, left)
            colour = NOT_RUN if count is None or count[1] == 0 else rate_colour(count[0] / count[1])
            draw.ellipse([u - DOT_PX, v - DOT_PX, u + DOT_PX, v + DOT_PX], fill=colour, outline=INK)
            label = "–" if count is None else f"{100 * count[0] / max(count[1], 1):.0f}%"
            draw.text((u - 12, v - 10), label, fill=INK, font=font(11))
            if count is not None:
                draw.text((u - 10, v + 2), f"{count[0]}/{count[1]}", fill=INK, font=font(9))
    return image
