"""Inline SVG charts for the reports: no JavaScript, no network, prints as vectors.

Series are thinned with min/max decimation (each bucket keeps its extremes at
their own times), so peaks survive however long the run. Axes get "nice"
ticks, labels carry units. A series of ``points`` is a scatter (one dot a
value, never thinned); a chart's ``limits`` are dashed lines across the plot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from html import escape

import numpy as np

from qualify.sinks.decimation import minmax_indices
from qualify.sinks.values import setting, significant

PALETTE = ("#1f5fa8", "#d1495b", "#2e8b57", "#edae49", "#6a4c93", "#00798c")
WIDTH, HEIGHT = 760, 230
MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, MARGIN_BOTTOM = 64, 16, 26, 40
LEGEND_ROW = 16  # the height of the legend's own line above the plot
MAX_POINTS = 1600  # per series, after min/max decimation
TENTHS = 'transform="scale(0.1)"'  # polylines are drawn in tenths of a pixel (see _points)


@dataclass
class Series:
    """One line: x and y arrays, a label, and optional dash style; ``markers`` puts a circle
    on each value, ``points`` draws only dots (a scatter)."""

    x: np.ndarray
    y: np.ndarray
    label: str
    dashed: bool = False
    markers: bool = False
    points: bool = False
    color: str | None = None  # else the palette's, by the series' place


@dataclass
class Band:
    """A horizontal band between two y values over an x range (e.g. a limit)."""

    x0: float
    x1: float
    y0: float
    y1: float
    label: str


@dataclass
class Limit:
    """A limit drawn as a dashed line across the plot: at x = value (``axis="x"``) or at
    y = value."""

    value: float
    label: str
    axis: str = "y"


@dataclass
class Chart:
    """A 2-D chart with axes, series, limit bands and lines, and a legend; ``note`` is
    written at the plot's top right (e.g. a limit off scale)."""

    title: str
    x_label: str
    y_label: str
    series: list[Series] = field(default_factory=list)
    bands: list[Band] = field(default_factory=list)
    vlines: list[tuple[float, str]] = field(default_factory=list)
    log_x: bool = False
    limits: list[Limit] = field(default_factory=list)
    note: str = ""
    width: int = WIDTH
    height: int = HEIGHT
    legend_above: bool = False  # the legend and note on a line of their own above the plot
    pad_x: float = 0.0  # of the x range, each side (a scatter's dots stay off the frame)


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
    return significant(value, 6)


def _thin(s: Series) -> tuple[np.ndarray, np.ndarray]:
    if s.markers or s.points or s.x.size <= MAX_POINTS:
        return s.x, s.y
    keep = minmax_indices(s.y, max(3, math.ceil(2 * s.y.size / MAX_POINTS)))
    return s.x[keep], s.y[keep]


def _points(x: np.ndarray, y: np.ndarray) -> str:
    """SVG polyline points "x,y x,y ..." in tenths of a pixel, as integers (the polyline is
    drawn scaled by 0.1: :data:`TENTHS`). One format call: a per-point loop was two thirds
    of a run page's time, and integers format in 40 % of the time of "%.1f"."""
    tenths = np.rint(np.column_stack([x, y]).ravel() * 10).astype(np.int64).tolist()
    return " ".join(["%d,%d"] * x.size) % tuple(tenths)


def _dots(x: np.ndarray, y: np.ndarray) -> str:
    """SVG path data of a dot at each point, in tenths of a pixel: a tenth-long segment
    that the round line cap of the ``points`` style draws as a dot (10 bytes a point)."""
    tenths = np.rint(np.column_stack([x, y]).ravel() * 10).astype(np.int64).tolist()
    return "".join(["M%d %dh1"] * x.size) % tuple(tenths)


def render(chart: Chart) -> str:
    """The chart as an inline <svg> element (a string of trusted markup; labels escaped)."""
    thinned = [(s, *_thin(s)) for s in chart.series]
    xs = [x for _, x, _ in thinned if x.size] + [np.array([b.x0, b.x1]) for b in chart.bands]
    ys = [y for _, _, y in thinned if y.size] + [np.array([b.y0, b.y1]) for b in chart.bands]
    xs += [np.array([v]) for v, _ in chart.vlines]
    xs += [np.array([m.value]) for m in chart.limits if m.axis == "x"]
    ys += [np.array([m.value]) for m in chart.limits if m.axis != "x"]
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
    x_lo, x_hi = x_lo - chart.pad_x * (x_hi - x_lo), x_hi + chart.pad_x * (x_hi - x_lo)
    width, height = chart.width, chart.height
    top = MARGIN_TOP + (LEGEND_ROW if chart.legend_above else 0)
    key_y = MARGIN_TOP + 8 if chart.legend_above else top + 14  # the legend's and note's line
    plot_w = width - MARGIN_LEFT - MARGIN_RIGHT
    plot_h = height - top - MARGIN_BOTTOM

    def px(x: np.ndarray | float) -> np.ndarray:
        return MARGIN_LEFT + (np.asarray(transform(x), dtype=float) - x_lo) / (x_hi - x_lo) * plot_w

    def py(y: np.ndarray | float) -> np.ndarray:
        return top + (y_hi - np.asarray(y, dtype=float)) / (y_hi - y_lo) * plot_h

    out = [
        f'<svg class="chart" viewBox="0 0 {width} {height}" role="img" '
        f'aria-label="{escape(chart.title)}" xmlns="http://www.w3.org/2000/svg">',
        f'<text class="title" x="{MARGIN_LEFT}" y="16">{escape(chart.title)}</text>',
        f'<rect class="frame" x="{MARGIN_LEFT}" y="{top}" width="{plot_w}" height="{plot_h}"/>',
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
        out.append(f'<line class="grid" x1="{x:.1f}" x2="{x:.1f}" y1="{top}" y2="{top + plot_h}"/>')
        label_y = top + plot_h + 14
        out.append(
            f'<text class="tick" x="{x:.1f}" y="{label_y}" text-anchor="middle">{_fmt(tick)}</text>'
        )
    out.append(
        f'<text class="label" x="{MARGIN_LEFT + plot_w / 2}" y="{height - 6}" text-anchor="middle">'
        f"{escape(chart.x_label)}</text>"
    )
    out.append(
        f'<text class="label" transform="translate(14 {top + plot_h / 2}) rotate(-90)" '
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
            f'<line class="marker" x1="{x:.1f}" x2="{x:.1f}" y1="{top}" '
            f'y2="{top + plot_h}"><title>{escape(label)}</title></line>'
        )
    for limit in chart.limits:
        if limit.axis == "x":
            x = float(px(limit.value))
            ends = f'x1="{x:.1f}" x2="{x:.1f}" y1="{top}" y2="{top + plot_h}"'
        else:
            y = float(py(limit.value))
            ends = f'x1="{MARGIN_LEFT}" x2="{MARGIN_LEFT + plot_w}" y1="{y:.1f}" y2="{y:.1f}"'
        out.append(f'<line class="limit" {ends}><title>{escape(limit.label)}</title></line>')
    if chart.note:
        out.append(
            f'<text class="note" x="{MARGIN_LEFT + plot_w - 6}" y="{key_y}" text-anchor="end">{escape(chart.note)}</text>'
        )
    legend = []
    for i, (s, x, y) in enumerate(thinned):
        color = s.color or PALETTE[i % len(PALETTE)]
        ok = np.isfinite(y) & np.isfinite(x)
        if s.points:
            out.append(
                f'<path class="points" {TENTHS} d="{_dots(px(x[ok]), py(y[ok]))}" stroke="{color}"/>'
            )
            legend.append((color, s.label, "dot"))
            continue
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
        legend.append((color, s.label, "dashed" if s.dashed else "line"))
    lx = MARGIN_LEFT + 8
    for color, label, kind in legend:
        dash = ' stroke-dasharray="5 3"' if kind == "dashed" else ""
        if kind == "dot":  # a scatter's
            out.append(f'<circle cx="{lx + 8}" cy="{key_y - 4}" r="3" fill="{color}"/>')
        else:
            out.append(
                f'<line x1="{lx}" x2="{lx + 16}" y1="{key_y - 4}" y2="{key_y - 4}" stroke="{color}" stroke-width="2"{dash}/>'
            )
        out.append(f'<text class="legend" x="{lx + 20}" y="{key_y}">{escape(label)}</text>')
        lx += 28 + 6.5 * len(label)
    out.append("</svg>")
    return "\n".join(out)


def _on_scale(finite: np.ndarray, limit: float) -> bool:
    """Whether a limit is near enough the data to be drawn with it: within twice the data's
    span (further, the data would shrink to a line or a single bar)."""
    lo, hi = float(finite.min()), float(finite.max())
    span = hi - lo or abs(hi) or 1.0
    return lo - 2.05 * span <= limit <= hi + 2.05 * span


def histogram(
    values: np.ndarray, limit: float, title: str, x_label: str, bins: int = 20, unit: str = ""
) -> str:
    """A histogram of a metric over Monte Carlo runs, the limit drawn as a dashed line."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return f'<p class="empty">{escape(title)}: no values</p>'
    lo, hi = float(finite.min()), float(finite.max())
    span = hi - lo or abs(hi) or 1.0
    lo, hi = lo - 0.05 * span, hi + 0.05 * span
    limit_text = f"limit {setting(limit)} {unit}".rstrip()
    side = "higher" if limit > float(finite.max()) else "lower"
    limit_shown = _on_scale(finite, limit)
    if limit_shown:
        lo, hi = min(lo, limit), max(hi, limit)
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
        limits=[Limit(limit, limit_text, axis="x")] if limit_shown else [],
        note="" if limit_shown else f"{limit_text}: off scale, {side}",
        legend_above=True,
    )
    return render(chart)


SCATTER_WIDTH, SCATTER_HEIGHT = 480, 250


def scatter(
    title: str,
    x_label: str,
    y_label: str,
    series: list[Series],
    limit: float,
    limit_text: str,
) -> str:
    """A metric (y) against a parameter (x) as dots, a series a group (e.g. by verdict), the
    limit drawn as a dashed horizontal line, or noted as off scale (above or below) when it
    is more than twice the data's span away."""
    shown = [replace(s, points=True) for s in series if s.y.size]
    ys = np.concatenate([s.y for s in shown]) if shown else np.array([])
    finite = ys[np.isfinite(ys)]
    if finite.size == 0:
        return f'<p class="empty">{escape(title)}: no values</p>'
    on_scale = _on_scale(finite, limit)
    side = "above" if limit > float(finite.max()) else "below"
    chart = Chart(
        title=title,
        x_label=x_label,
        y_label=y_label,
        series=shown,
        limits=[Limit(limit, limit_text)] if on_scale else [],
        note="" if on_scale else f"{limit_text}: off scale, {side}",
        width=SCATTER_WIDTH,
        height=SCATTER_HEIGHT,
        legend_above=True,
        pad_x=0.03,
    )
    return render(chart)
