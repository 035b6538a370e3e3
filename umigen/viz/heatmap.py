"""An evaluation report's success rates as a task × robot heatmap, each cell labelled with its counts."""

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
