"""Inline SVG charts for the reports: no JavaScript, no network, prints as vectors.

Series are thinned with min/max decimation (each bucket keeps its extremes at
their own times), so peaks survive however long the run. Axes get "nice"
ticks, labels carry units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from html import escape

import numpy as np

from qualify.sinks.decimation import minmax_indices

PALETTE = ("#1f5fa8", "#d1495b", "#2e8b57", "#edae49", "#6a4c93", "#00798c")
WIDTH, HEIGHT = 760, 230
MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, MARGIN_BOTTOM = 64, 16, 26, 40
MAX_POINTS = 1600  # per series, after min/max decimation
TENTHS = 'transform="scale(0.1)"'  # polylines are drawn in tenths of a pixel (see _points)


@dataclass
class Series:
    """One line: x and y arrays, a label, and optional dash style."""

    x: np.ndarray
    y: np.ndarray
    label: str
    dashed: bool = False
    markers: bool = False


@dataclass
class Band:
    """A horizontal band between two y values over an x range (e.g. a limit)."""

    x0: float
    x1: float
    y0: float
    y1: float
    label: str


@dataclass
class Chart:
    """A 2-D chart with axes, series, limit bands and lines, and a legend."""

    title: str
    x_label: str
    y_label: str
    series: list[Series] = field(default_factory=list)
    bands: list[Band] = field(default_factory=list)
    vlines: list[tuple[float, str]] = field(default_factory=list)
    log_x: bool = False


def nice_ticks(lo: float, hi: float, count: int = 6) -> list[float]:
    """Round tick values covering [lo, hi]."""
    if not math.isfinite(lo) or not math.isfinite(hi):
        return [0.0]
    if hi <= lo:
        hi = lo + (abs(lo) or 1.0)
    raw = (hi - lo) / max(count - 1, 1)
    magnitude = 10 ** math.floor(math.log10(raw))
    step = next(m * magnitude for m in (1, 2, 2.5, 5, 10) if m * magnitude >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    value = first
    while value <= hi + 1e-9 * step:
        ticks.append(0.0 if abs(value) < step * 1e-9 else value)
        value += step
    return ticks


def _fmt(value: float) -> str:
    if value == 0:
        return "0"
    if abs(value) >= 1e4 or abs(value) < 1e-3:
        return f"{value:.1e}"
    return f"{value:.6g}"


def _thin(s: Series) -> tuple[np.ndarray, np.ndarray]:
    if s.markers or s.x.size <= MAX_POINTS:
        return s.x, s.y
    keep = minmax_indices(s.y, max(3, math.ceil(2 * s.y.size / MAX_POINTS)))
    return s.x[keep], s.y[keep]


def _points(x: np.ndarray, y: np.ndarray) -> str:
    """SVG polyline points "x,y x,y ..." in tenths of a pixel, as integers (the polyline is
    drawn scaled by 0.1: :data:`TENTHS`). One format call: a per-point loop was two thirds
    of a run page's time, and integers format in 40 % of the time of "%.1f"."""
    tenths = np.rint(np.column_stack([x, y]).ravel() * 10).astype(np.int64).tolist()
    return " ".join(["%d,%d"] * x.size) % tuple(tenths)


def render(chart: Chart) -> str:
    """The chart as an inline <svg> element (a string of trusted markup; labels escaped)."""
    thinned = [(s, *_thin(s)) for s in chart.series]
    xs = [x for _, x, _ in thinned if x.size] + [np.array([b.x0, b.x1]) for b in chart.bands]
    ys = [y for _, _, y in thinned if y.size] + [np.array([b.y0, b.y1]) for b in chart.bands]
    xs += [np.array([v]) for v, _ in chart.vlines]
    if not xs or not ys:
        return f'<p class="empty">{escape(chart.title)}: no data</p>'
    x_all = np.concatenate(xs)
    y_all = np.concatenate(ys)
    finite = np.isfinite(y_all)
    y_lo, y_hi = (
        (float(y_all[finite].min()), float(y_all[finite].max())) if finite.any() else (0, 1)
    )
    pad = 0.05 * (y_hi - y_lo or abs(y_hi) or 1.0)
    y_lo, y_hi = y_lo - pad, y_hi + pad
    transform = np.log10 if chart.log_x else (lambda v: v)
    x_lo, x_hi = float(transform(x_all.min())), float(transform(x_all.max()))
    if x_hi <= x_lo:
        x_hi = x_lo + 1.0
    plot_w = WIDTH - MARGIN_LEFT - MARGIN_RIGHT
    plot_h = HEIGHT - MARGIN_TOP - MARGIN_BOTTOM

    def px(x: np.ndarray | float) -> np.ndarray:
        return MARGIN_LEFT + (np.asarray(transform(x), dtype=float) - x_lo) / (x_hi - x_lo) * plot_w

    def py(y: np.ndarray | float) -> np.ndarray:
        return MARGIN_TOP + (y_hi - np.asarray(y, dtype=float)) / (y_hi - y_lo) * plot_h

    out = [
        f'<svg class="chart" viewBox="0 0 {WIDTH} {HEIGHT}" role="img" '
        f'aria-label="{escape(chart.title)}" xmlns="http://www.w3.org/2000/svg">',
        f'<text class="title" x="{MARGIN_LEFT}" y="16">{escape(chart.title)}</text>',
        f'<rect class="frame" x="{MARGIN_LEFT}" y="{MARGIN_TOP}" width="{plot_w}" height="{plot_h}"/>',
    ]
    for tick in nice_ticks(y_lo, y_hi):
        y = float(py(tick))
        out.append(
            f'<line class="grid" x1="{MARGIN_LEFT}" x2="{MARGIN_LEFT + plot_w}" y1="{y:.1f}" y2="{y:.1f}"/>'
        )
        out.append(
            f'<text class="tick" x="{MARGIN_LEFT - 6}" y="{y + 4:.1f}" text-anchor="end">{_fmt(tick)}</text>'
        )
    x_ticks = (
        [
            10**e
            for e in range(math.floor(x_lo), math.ceil(x_hi) + 1)
            if x_lo - 1e-9 <= e <= x_hi + 1e-9
        ]
        if chart.log_x
        else nice_ticks(x_lo, x_hi, 8)
    )
    for tick in x_ticks:
        x = float(px(tick))
        out.append(
            f'<line class="grid" x1="{x:.1f}" x2="{x:.1f}" y1="{MARGIN_TOP}" y2="{MARGIN_TOP + plot_h}"/>'
        )
        label_y = MARGIN_TOP + plot_h + 14
        out.append(
            f'<text class="tick" x="{x:.1f}" y="{label_y}" text-anchor="middle">{_fmt(tick)}</text>'
        )
    out.append(
        f'<text class="label" x="{MARGIN_LEFT + plot_w / 2}" y="{HEIGHT - 6}" text-anchor="middle">'
        f"{escape(chart.x_label)}</text>"
    )
    out.append(
        f'<text class="label" transform="translate(14 {MARGIN_TOP + plot_h / 2}) rotate(-90)" '
        f'text-anchor="middle">{escape(chart.y_label)}</text>'
    )
    for band in chart.bands:
        x0, x1 = float(px(band.x0)), float(px(band.x1))
        y0, y1 = float(py(max(band.y0, band.y1))), float(py(min(band.y0, band.y1)))
        out.append(
            f'<rect class="band" x="{x0:.1f}" y="{y0:.1f}" width="{max(x1 - x0, 0):.1f}" '
            f'height="{max(y1 - y0, 0):.1f}"><title>{escape(band.label)}</title></rect>'
        )
    for value, label in chart.vlines:
        x = float(px(value))
        out.append(
            f'<line class="marker" x1="{x:.1f}" x2="{x:.1f}" y1="{MARGIN_TOP}" '
            f'y2="{MARGIN_TOP + plot_h}"><title>{escape(label)}</title></line>'
        )
    legend = []
    for i, (s, x, y) in enumerate(thinned):
        color = PALETTE[i % len(PALETTE)]
        ok = np.isfinite(y)
        points = _points(px(x[ok]), py(y[ok]))
        dash = ' stroke-dasharray="5 3"' if s.dashed else ""
        if s.markers:
            for a, b in zip(px(x[ok]), py(y[ok]), strict=True):
                out.append(f'<circle cx="{a:.1f}" cy="{b:.1f}" r="3" fill="{color}"/>')
            if ok.sum() > 1:
                out.append(
                    f'<polyline class="series" {TENTHS} points="{points}" stroke="{color}"{dash}/>'
                )
        else:
            out.append(
                f'<polyline class="series" {TENTHS} points="{points}" stroke="{color}"{dash}/>'
            )
        legend.append((color, s.label, s.dashed))
    lx = MARGIN_LEFT + 8
    for color, label, dashed in legend:
        dash = ' stroke-dasharray="5 3"' if dashed else ""
        out.append(
            f'<line x1="{lx}" x2="{lx + 16}" y1="{MARGIN_TOP + 10}" y2="{MARGIN_TOP + 10}" stroke="{color}" stroke-width="2"{dash}/>'
        )
        out.append(
            f'<text class="legend" x="{lx + 20}" y="{MARGIN_TOP + 14}">{escape(label)}</text>'
        )
        lx += 28 + 6.5 * len(label)
    out.append("</svg>")
    return "\n".join(out)


def histogram(values: np.ndarray, limit: float, title: str, x_label: str, bins: int = 20) -> str:
    """A histogram of a metric over Monte Carlo runs, the limit drawn as a vertical line."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return f'<p class="empty">{escape(title)}: no values</p>'
    lo, hi = float(finite.min()), float(finite.max())
    span = hi - lo or abs(hi) or 1.0
    lo, hi = lo - 0.05 * span, hi + 0.05 * span
    limit_shown = lo - 2 * span <= limit <= hi + 2 * span  # else the data would be one bar
    if limit_shown:
        lo, hi = min(lo, limit), max(hi, limit)
    else:
        title += f"; limit {limit:g} off scale"
    counts, edges = np.histogram(finite, bins=bins, range=(lo, hi))
    x = np.repeat(edges, 2)[1:-1]
    y = np.repeat(counts, 2).astype(float)
    chart = Chart(
        title=title,
        x_label=x_label,
        y_label="runs",
        series=[
            Series(
                np.concatenate([[edges[0]], x, [edges[-1]]]), np.concatenate([[0], y, [0]]), "runs"
            )
        ],
        vlines=[(limit, f"limit {limit:g}")] if limit_shown else [],
    )
    return render(chart)
