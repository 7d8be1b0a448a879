"""The HTML of ``qualify compare``: offline, printable, like the campaign report.

    <out>/index.html          sides, regressions, criteria side by side, Monte Carlo shift
                              with overlaid histograms, changed and unmatched runs, inputs
    <out>/runs/<id>.html      a changed run: its criteria in A and B, and its torque and
                              position tracking errors of A and B overlaid

Rendered with the campaign report's Jinja2 environment (templates ``compare.html`` and
``compare_run.html``, extending ``base.html``); the charts are
:mod:`qualify.sinks.plots`' inline SVG, decimated to a bounded size.
"""

from __future__ import annotations

import datetime as dt
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from qualify import __version__
from qualify.errors import OutputError
from qualify.io.files import atomic_write, verified_run_file
from qualify.sinks.parquet import SIGNALS_FILE
from qualify.sinks.plots import Band, Chart, Series, render
from qualify.units import DEG_PER_RAD

MAX_TABLE_RUNS = 500  # changed runs listed on the index page (all are in comparison.json)
MAX_LISTED_IDS = 200  # unmatched run ids listed on the index page
MAX_REGRESSIONS = 500  # regressions listed on the index page
OVERLAY_COLUMNS = ("time_s", "torque_ref_Nm", "torque_load_Nm", "theta_cmd_rad", "theta_a_rad")


def _text(value: Any, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    return f"{value:.4g} {unit}".strip()


def _signed(value: Any, unit: str = "") -> str:
    if value is None:
        return ""
    return ("+" if value > 0 else "") + _text(value, unit)


def _write(path: Path, text: str) -> None:
    atomic_write(path, lambda handle: handle.write(text.encode()))


def _generated() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def _environment():
    from qualify.sinks.report import _environment as environment

    return environment()


# ----------------------------------------------------------------------------- charts


def overlaid_histogram(
    values_a: np.ndarray,
    values_b: np.ndarray,
    limits: tuple[float | None, float | None],
    title: str,
    x_label: str,
    bins: int = 20,
) -> str:
    """Histograms of A's and B's values on common bins, A dashed, with the limits drawn (one
    line when A's and B's are the same)."""
    a = values_a[np.isfinite(values_a)]
    b = values_b[np.isfinite(values_b)]
    both = np.concatenate([a, b])
    if both.size == 0:
        return f'<p class="empty">{title}: no values</p>'
    lo, hi = float(both.min()), float(both.max())
    span = hi - lo or abs(hi) or 1.0
    lo, hi = lo - 0.05 * span, hi + 0.05 * span
    lines = []
    shown = sorted({v for v in limits if v is not None})
    for value in shown:
        if lo - 2 * span <= value <= hi + 2 * span:  # else the data would be one bar
            lo, hi = min(lo, value), max(hi, value)
            which = "limit" if len(shown) == 1 else f"limit {'A' if value == limits[0] else 'B'}"
            lines.append((value, f"{which} {value:g}"))
        else:
            title += f"; limit {value:g} off scale"
    edges = np.linspace(lo, hi, bins + 1)
    series = []
    for label, values, dashed in (("A", a, True), ("B", b, False)):
        counts, _ = np.histogram(values, bins=edges)
        x = np.concatenate([[edges[0]], np.repeat(edges, 2)[1:-1], [edges[-1]]])
        y = np.concatenate([[0.0], np.repeat(counts, 2).astype(float), [0.0]])
        series.append(Series(x, y, f"{label} ({values.size} runs)", dashed=dashed))
    return render(Chart(title, x_label, "runs", series, vlines=lines))


def _bands(criteria: list[dict[str, Any]], metrics: dict[str, float], end: float) -> list[Band]:
    """+-limit (times the metric's scale) over each window of B's criteria on one of
    ``metrics``: the limits on the largest tracking error."""
    bands = []
    for c in criteria:
        scale = metrics.get(c.get("metric"))
        if scale is not None and isinstance(c.get("limit"), int | float):
            window = c.get("window") or {}
            start = window.get("start_s") or 0.0
            stop = window.get("end_s") or end
            limit = c["limit"] * scale
            bands.append(Band(start, stop, -limit, limit, f"{c['id']} (B): +-{c['limit']:g}"))
    return bands


def _signals(folder: Path, record: dict[str, Any]) -> tuple[pd.DataFrame | None, str]:
    """A run's stored tracking signals (after checking the file's SHA-256), or why not."""
    run_dir = folder / "runs" / record["id"]
    try:
        path = verified_run_file(run_dir, record, SIGNALS_FILE)
    except OutputError as exc:
        return None, str(exc)
    if path is None:
        return None, f"{run_dir}: no {SIGNALS_FILE} stored for this run"
    missing = [c for c in OVERLAY_COLUMNS if c not in set(pq.read_schema(path).names)]
    if missing:
        return None, f"{path}: no column {', '.join(missing)}"
    return pd.read_parquet(path, columns=list(OVERLAY_COLUMNS)), ""


def overlay_charts(
    signals: tuple[pd.DataFrame | None, pd.DataFrame | None], criteria_b: list[dict[str, Any]]
) -> list[str]:
    """Torque and position tracking errors of A (dashed) and B, each on its own time axis,
    with B's absolute-error limits as bands."""
    torque, position, end, peak = [], [], 0.0, 1.0
    for label, frame, dashed in (("A", signals[0], True), ("B", signals[1], False)):
        if frame is None:
            continue
        t = frame["time_s"].to_numpy()
        end = max(end, float(t[-1]) if t.size else 0.0)
        reference = frame["torque_ref_Nm"].to_numpy()
        error = frame["torque_load_Nm"].to_numpy() - reference
        if label == "B" and reference.size:  # torque_max_pct is in % of B's peak reference
            peak = float(np.max(np.abs(reference))) or 1.0
        torque.append(Series(t, error, f"{label}: T_L - T_r", dashed=dashed))
        angle = (frame["theta_a_rad"].to_numpy() - frame["theta_cmd_rad"].to_numpy()) * DEG_PER_RAD
        position.append(Series(t, angle, f"{label}: theta_a - theta_cmd", dashed=dashed))
    if not torque:
        return []
    return [
        render(
            Chart(
                "Torque tracking error, A and B",
                "time [s]",
                "T_L - T_r [Nm]",
                torque,
                bands=_bands(
                    criteria_b, {"torque_max_Nm": 1.0, "torque_max_pct": peak / 100.0}, end
                ),
            )
        ),
        render(
            Chart(
                "Position tracking error, A and B",
                "time [s]",
                "theta_a - theta_cmd [deg]",
                position,
                bands=_bands(criteria_b, {"position_max_deg": 1.0}, end),
            )
        ),
    ]


# ----------------------------------------------------------------------------- pages


def _criterion_rows(comparison: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for row in comparison["criteria"]:
        a, b = row["a"] or {}, row["b"] or {}
        unit = b.get("unit") or a.get("unit") or ""
        rows.append(
            {
                **row,
                "requirement": b.get("requirement") or a.get("requirement") or "",
                "metric": b.get("metric") or a.get("metric"),
                "limit": f"{_text(a.get('limit'), unit) if a else '-'} / "
                f"{_text(b.get('limit'), unit) if b else '-'}",
                "verdict_a": a.get("verdict", "-"),
                "verdict_b": b.get("verdict", "-"),
                "worst": f"{_text(a.get('worst'), unit) if a else '-'} / "
                f"{_text(b.get('worst'), unit) if b else '-'}",
                "worst_delta": _signed(row["worst_delta"], unit),
                "margin": f"{_text(a.get('worst_margin'), unit) if a else '-'} / "
                f"{_text(b.get('worst_margin'), unit) if b else '-'}",
                "margin_delta": _signed(row["margin_delta"], unit)
                + (
                    f" ({_signed(row['margin_delta_pct_of_limit'])} % of limit)"
                    if row["margin_delta_pct_of_limit"] is not None
                    else ""
                ),
                "yield": f"{_text(a.get('yield_pct')) if a else '-'} / "
                f"{_text(b.get('yield_pct')) if b else '-'} %",
            }
        )
    return rows


def _run_row(run: dict[str, Any], criterion_ids: list[str]) -> dict[str, Any]:
    by_id = {c["id"]: c for c in run["criteria"]}
    cells = []
    for cid in criterion_ids:
        c = by_id.get(cid)
        if c is None or c["a"] is None or c["b"] is None:
            cells.append({"text": "-", "verdict": "", "regression": False})
            continue
        unit = c["b"]["unit"]
        delta = f" ({_signed(c['value_delta'])})" if c["value_delta"] else ""
        cells.append(
            {
                "text": f"{_text(c['a']['value'])} / {_text(c['b']['value'], unit)}{delta}",
                "verdict": c["b"]["verdict"],
                "regression": c["regression"],
            }
        )
    return {**run, "cells": cells}


def _ids_text(ids: list[str]) -> str:
    more = len(ids) - MAX_LISTED_IDS
    return ", ".join(ids[:MAX_LISTED_IDS]) + (f" and {more} more" if more > 0 else "")


def _render_run_page(
    env,
    out: Path,
    run: dict[str, Any],
    folders: tuple[Path, Path],
    documents: tuple[dict[str, Any], dict[str, Any]],
    comparison: dict[str, Any],
) -> list[str]:
    records = [next(r for r in doc["runs"] if r["id"] == run["id"]) for doc in documents]
    loaded = [_signals(folder, record) for folder, record in zip(folders, records, strict=True)]
    notes = [
        f"run {run['id']}: signals of {side} not shown: {why}"
        for side, (_, why) in zip("AB", loaded, strict=True)
        if why
    ]
    charts = overlay_charts((loaded[0][0], loaded[1][0]), documents[1]["criteria"])
    rows = []
    for c in run["criteria"]:
        a, b = c["a"] or {}, c["b"] or {}
        unit = b.get("unit") or a.get("unit") or ""
        rows.append(
            {
                **c,
                "value_a": _text(a.get("value"), unit) if a else "-",
                "value_b": _text(b.get("value"), unit) if b else "-",
                "limit_a": _text(a.get("limit"), unit) if a else "-",
                "limit_b": _text(b.get("limit"), unit) if b else "-",
                "margin_a": _text(a.get("margin"), unit) if a else "-",
                "margin_b": _text(b.get("margin"), unit) if b else "-",
                "value_delta_text": _signed(c["value_delta"], unit),
                "margin_delta_text": _signed(c["margin_delta"], unit),
                "verdict_a": a.get("verdict", "-"),
                "verdict_b": b.get("verdict", "-"),
                "message": b.get("message") or "",
            }
        )
    html = env.get_template("compare_run.html").render(
        comparison=comparison,
        run=run,
        criteria=rows,
        charts=charts,
        notes=notes,
        version=__version__,
        generated=_generated(),
    )
    _write(out / run["page"], html)
    return notes


def render_comparison(
    out: Path,
    comparison: dict[str, Any],
    folders: tuple[Path, Path],
    documents: tuple[dict[str, Any], dict[str, Any]],
) -> list[str]:
    """Write the comparison's index.html and its run pages to ``out`` (a run page of an
    earlier comparison there that this one has not is removed); what could not be shown."""
    from qualify.run.compare import criterion_values

    env = _environment()
    out.mkdir(parents=True, exist_ok=True)
    matched = comparison["runs"]["matched_runs"]
    paged = [r for r in matched if r["page"]]
    runs_dir = out / "runs"
    if runs_dir.is_dir():
        keep = {Path(r["page"]).name for r in paged}
        for stale in runs_dir.glob("*.html"):
            if stale.name not in keep:
                stale.unlink()
    notes: list[str] = []
    for run in paged:
        notes += _render_run_page(env, out, run, folders, documents, comparison)
    histograms = []
    for shift in comparison["distributions"]:
        point = f" at {shift['point']}" if shift["point"] else ""
        title = f"{shift['criterion']}{point}: {shift['metric']}"
        histograms.append(
            overlaid_histogram(
                criterion_values(documents[0], shift["criterion"], shift["point"]),
                criterion_values(documents[1], shift["criterion"], shift["point"]),
                (shift["limit_a"], shift["limit_b"]),
                title,
                f"{shift['metric']} [{shift['unit']}]",
            )
        )
    distributions = [
        {
            **s,
            "mean": f"{_text(s['mean_a'])} / {_text(s['mean_b'], s['unit'])}",
            "mean_shift_text": _signed(s["mean_shift"], s["unit"]),
            "p95": f"{_text(s['p95_a'])} / {_text(s['p95_b'], s['unit'])}",
            "p95_shift_text": _signed(s["p95_shift"], s["unit"]),
            "ks": f"{_text(s['ks_statistic'])} (p = {_text(s['ks_p_value'])})",
            "mw": f"{_text(s['mann_whitney_u'])} (p = {_text(s['mann_whitney_p_value'])})",
            "chart": chart,
        }
        for s, chart in zip(comparison["distributions"], histograms, strict=True)
    ]
    common = [r["id"] for r in comparison["criteria"] if r["in"] == "both"]
    changed = [r for r in matched if r["changed"]]
    changed.sort(key=lambda r: (not r["regression"], r["verdict"]["a"] == r["verdict"]["b"]))
    html = env.get_template("compare.html").render(
        c=comparison,
        criteria=_criterion_rows(comparison),
        criterion_ids=common,
        distributions=distributions,
        changed=[_run_row(r, common) for r in changed[:MAX_TABLE_RUNS]],
        changed_more=max(len(changed) - MAX_TABLE_RUNS, 0),
        only_a=_ids_text(comparison["runs"]["only_a"]),
        only_b=_ids_text(comparison["runs"]["only_b"]),
        notes=notes,
        max_regressions=MAX_REGRESSIONS,
        version=__version__,
        generated=_generated(),
    )
    _write(out / "index.html", html)
    return notes
