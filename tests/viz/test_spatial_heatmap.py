"""The spatial experiment's heatmap (the paper's Fig. 7): one panel per policy, each evaluated point a
disc in its success rate's colour, where the point lies on the table."""

from __future__ import annotations

import numpy as np

from umigen.viz.heatmap import NOT_RUN, PANEL_PX, rate_colour, spatial_heatmap

REGION = ((-0.12, -0.12), (0.12, 0.12))


def _has(image: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    return np.all(image == np.array(colour, dtype=np.uint8), axis=-1)


def test_each_point_is_drawn_in_its_rates_colour_in_its_policys_panel() -> None:
    panels = {
        "VAO on": [((0.1, 0.1), (10, 10)), ((-0.1, -0.1), (0, 10))],
        "VAO off": [((0.1, 0.1), (5, 10)), ((-0.1, -0.1), None)],
    }
    image = np.asarray(spatial_heatmap(panels, REGION, [(0.0, 0.0)], "Lift"))
    assert image.shape[0] > PANEL_PX and image.shape[1] > 2 * PANEL_PX
    half = image.shape[1] // 2
    on, off = image[:, :half], image[:, half:]
    assert _has(on, rate_colour(1.0)).sum() > 200 and _has(on, rate_colour(0.0)).sum() > 200
    assert _has(off, rate_colour(0.5)).sum() > 200 and _has(off, NOT_RUN).sum() > 200
    assert not _has(off, rate_colour(1.0)).any()
    # x up (away from the robot), y to the left: (0.1, 0.1) is top left, (-0.1, -0.1) bottom right
    ys, xs = np.nonzero(_has(on, rate_colour(1.0)))
    yr, xr = np.nonzero(_has(on, rate_colour(0.0)))
    assert ys.mean() < yr.mean() and xs.mean() < xr.mean()
