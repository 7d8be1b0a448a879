"""SVG charts read back: where a series' points land on the plot, in pixels."""

from __future__ import annotations

import math
import re

import numpy as np

from qualify.sinks.plots import (
    HEIGHT,
    MARGIN_BOTTOM,
    MARGIN_LEFT,
    MARGIN_RIGHT,
    MARGIN_TOP,
    MAX_POINTS,
    WIDTH,
    Chart,
    Series,
    render,
)


def drawn_points(svg: str) -> np.ndarray:
    """The first polyline's points in pixels (its coordinates are drawn scaled by 0.1)."""
    match = re.search(r'<polyline class="series" transform="scale\(0.1\)" points="([^"]+)"', svg)
    assert match, "no polyline drawn in tenths of a pixel"
    return np.array([[int(v) for v in p.split(",")] for p in match.group(1).split()]) / 10


def test_a_series_spans_the_plot_and_keeps_its_spikes_in_place() -> None:
    x = np.linspace(0.0, 2.0, 20_001)
    y = 0.1 * np.sin(math.pi * x)
    y[5_000], y[15_000] = 1.0, -1.0  # one-sample spikes at x = 0.5 and 1.5
    points = drawn_points(render(Chart("sine", "x", "y", [Series(x, y, "sin")])))
    plot_w = WIDTH - MARGIN_LEFT - MARGIN_RIGHT
    plot_h = HEIGHT - MARGIN_TOP - MARGIN_BOTTOM
    assert len(points) <= MAX_POINTS + 2  # min/max decimated
    assert abs(points[0, 0] - MARGIN_LEFT) <= 0.05
    assert abs(points[-1, 0] - (MARGIN_LEFT + plot_w)) <= 0.05
    assert np.all(np.diff(points[:, 0]) >= 0)
    pad = plot_h * 0.05 / 1.1  # the y range is padded by 5 % of the data's span each side
    top, bottom = np.argmin(points[:, 1]), np.argmax(points[:, 1])
    assert abs(points[top, 1] - (MARGIN_TOP + pad)) <= 0.06
    assert abs(points[bottom, 1] - (MARGIN_TOP + plot_h - pad)) <= 0.06
    assert abs(points[top, 0] - (MARGIN_LEFT + 0.25 * plot_w)) <= 0.05  # spikes survive
    assert abs(points[bottom, 0] - (MARGIN_LEFT + 0.75 * plot_w)) <= 0.05
