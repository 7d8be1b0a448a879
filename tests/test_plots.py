"""SVG charts read back: where a series' points and a scatter's dots land on the plot, in
pixels; where a limit is drawn, or said to be off scale."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from qualify.sinks.plots import (
    HEIGHT,
    LEGEND_ROW,
    MARGIN_BOTTOM,
    MARGIN_LEFT,
    MARGIN_RIGHT,
    MARGIN_TOP,
    MAX_POINTS,
    SCATTER_HEIGHT,
    SCATTER_WIDTH,
    WIDTH,
    Chart,
    Series,
    histogram,
    render,
    scatter,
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


def drawn_dots(svg: str) -> list[np.ndarray]:
    """Each scatter path's dots in pixels (``M x y h1`` in tenths of a pixel)."""
    paths = re.findall(r'<path class="points" transform="scale\(0.1\)" d="([^"]+)"', svg)
    return [
        np.array([[int(a), int(b)] for a, b in re.findall(r"M(-?\d+) (-?\d+)h1", d)]) / 10
        for d in paths
    ]


def test_a_scatter_puts_each_value_at_its_place_and_draws_the_limit() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0])
    y = np.array([10.0, 30.0, 20.0, 40.0])
    svg = scatter(
        "s",
        "p",
        "m",
        [Series(x[:3], y[:3], "pass"), Series(x[3:], y[3:], "fail")],
        45.0,
        "limit 45",
    )
    passed, failed = drawn_dots(svg)
    assert len(passed) == 3 and len(failed) == 1  # one dot a value, never thinned
    plot_w = SCATTER_WIDTH - MARGIN_LEFT - MARGIN_RIGHT
    top = MARGIN_TOP + LEGEND_ROW  # the legend has its own line above a scatter's plot
    plot_h = SCATTER_HEIGHT - top - MARGIN_BOTTOM
    # x spans 1..4 padded by 3 % each side; y spans 10..45 (the limit) padded by 5 %
    x_lo, x_hi = 1 - 0.09, 4 + 0.09
    y_lo, y_hi = 10 - 0.05 * 35, 45 + 0.05 * 35
    expected_x = MARGIN_LEFT + (x - x_lo) / (x_hi - x_lo) * plot_w
    expected_y = top + (y_hi - y) / (y_hi - y_lo) * plot_h
    drawn = np.vstack([passed, failed])
    assert np.allclose(drawn[:, 0], expected_x, atol=0.051)
    assert np.allclose(drawn[:, 1], expected_y, atol=0.051)
    (limit,) = re.findall(
        r'<line class="limit" x1="[\d.]+" x2="[\d.]+" y1="([\d.]+)" y2="([\d.]+)"', svg
    )
    limit_y = top + (y_hi - 45.0) / (y_hi - y_lo) * plot_h
    assert float(limit[0]) == float(limit[1]) == pytest.approx(limit_y, abs=0.051)
    assert "off scale" not in svg


def test_a_limit_far_from_the_values_is_noted_not_drawn() -> None:
    svg = scatter(
        "s", "p", "m", [Series(np.arange(5.0), np.arange(5.0) * 0.01, "pass")], 1.0, "limit ≤ 1 %"
    )
    assert 'class="limit"' not in svg
    assert "limit ≤ 1 %: off scale, above" in svg
    svg = histogram(np.array([0.02, 0.03, 0.05]), 1.0, "h", "x", unit="%")
    assert 'class="limit"' not in svg and "limit 1 %: off scale, higher" in svg
    svg = histogram(np.array([0.02, 0.03, 0.05]), 0.04, "h", "x", unit="%")
    assert svg.count('class="limit"') == 1 and "off scale" not in svg


def test_tick_labels_are_written_as_numbers_not_python_floats() -> None:
    svg = render(Chart("c", "x", "y", [Series(np.array([0.0, 1.0]), np.array([0.0, 2.5e-5]), "a")]))
    ticks = re.findall(r'<text class="tick"[^>]*>([^<]+)</text>', svg)
    assert "2.5×10⁻⁵" in ticks or "2×10⁻⁵" in ticks
    assert not [t for t in ticks if "e-" in t or "e+" in t]
