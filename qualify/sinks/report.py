"""HTML qualification reports rendered from stored results (never re-simulating).

    <out>/index.html                      every campaign, verdict, counts
    <out>/<campaign>/index.html           cover, criteria, Monte Carlo (distributions and the
                                          sensitivity to each dispersed parameter), run matrix,
                                          deviations, configuration, provenance, manifest, sign-off
    <out>/<campaign>/manifest.html        every artifact with size and SHA-256
    <out>/<campaign>/runs/<id>/index.html one page per run with its plots

Templates live in ``templates/`` (Jinja2, autoescaped), found through
:mod:`qualify.shipped`. Pages need no network: styles, scripts and SVG plots
are inline. Values are written by :mod:`qualify.sinks.values` (no Python
spellings: ``None``, ``True``, ``nan``).
"""

from __future__ import annotations

import datetime as dt
import functools
import math
import os
import re
from pathlib import Path
from typing import Any

import jinja2
import markupsafe
import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from qualify import __version__
from qualify.baselines import drawable_bands
from qualify.evaluate.criteria import ERROR, FAIL, PASS
from qualify.evaluate.metrics import METRICS
from qualify.io.files import atomic_write, read_json, sha256_of, verified_run_file
from qualify.measured.report import MODEL_FILE, MODEL_OVERLAYS, measured_page
from qualify.processes import map_in_workers
from qualify.rig.params import Rig, idealisations
from qualify.run.keep import ranked_sample
from qualify.shipped import TEMPLATES
from qualify.sinks.decimation import minmax_indices
from qualify.sinks.envelopes import ENVELOPES_FILE, STATISTICS
from qualify.sinks.envelopes import SIGNALS as ENVELOPED
from qualify.sinks.layout import RECORDING_FILE, layout_file
from qualify.sinks.parquet import SIGNALS_FILE
from qualify.sinks.plots import PALETTE, Band, Chart, Series, histogram, render, scatter
from qualify.sinks.results import read_results
from qualify.sinks.sensitivity import (
    Correlation,
    away_text,
    cell_codes,
    chance_level,
    finite_values,
    rank_correlation,
    rho_text,
    sentence,
)
from qualify.sinks.values import MISSING, number, setting, window_text
from qualify.units import DEG_PER_RAD

MANIFEST_ON_INDEX = 60
MATRIX_PAGE_ROWS = 100  # rows of the run matrix on screen at a time
DEVIATIONS_ON_INDEX = 200  # runs in error listed on the campaign page (the matrix filters all)
ENVELOPE_POINTS = 200  # per series of an envelope chart (a page has five such charts)
SCATTER_POINTS = 1000  # dots in a sensitivity scatter: the failing runs first, then a sample
_VERDICT_WORDS = {
    PASS: "PASS: all criteria met",
    FAIL: "FAIL: criteria not met",
    ERROR: "ERROR: {errors} of {runs} run(s) did not complete or could not be judged",
}


def breakable(text: Any) -> markupsafe.Markup:
    """Text, escaped, that may wrap after each ``.``, ``_`` and ``/`` (``<wbr>``): a long
    parameter name or path wraps there in a narrow column (on paper) instead of widening it."""
    escaped = str(markupsafe.escape(text))
    return markupsafe.Markup(re.sub(r"([._/])(?=.)", r"\1<wbr>", escaped))


@functools.cache  # one per process: compiling the templates is most of a small page's time
def _environment() -> jinja2.Environment:
    environment = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=jinja2.select_autoescape(["html"], default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    environment.filters["breakable"] = breakable
    environment.policies["json.dumps_kwargs"] = {"sort_keys": True, "separators": (",", ":")}
    return environment


def _write(path: Path, text: str, durable: bool = True) -> None:
    atomic_write(path, lambda handle: handle.write(text.encode()), durable)


def _flatten(tree: Any, prefix: str = "") -> list[tuple[str, str]]:
    if isinstance(tree, dict):
        rows = []
        for key, value in tree.items():
            rows += _flatten(value, f"{prefix}.{key}" if prefix else str(key))
        return rows
    if isinstance(tree, list) and tree and isinstance(tree[0], dict):
        return [row for i, item in enumerate(tree) for row in _flatten(item, f"{prefix}[{i}]")]
    return [(prefix, _value_text(tree))]


def _value_text(value: Any) -> str:
    """A configuration value as a reviewer reads it: no Python spellings (None, True)."""
    return setting(value)


def _limit_text(metric: str, limit: float, unit: str) -> str:
    return f"{'≤' if METRICS[metric].sense == 'max' else '≥'} {setting(limit)} {unit}".strip()


def _window_text(window: dict[str, Any]) -> str:
    return window_text(window.get("start_s"), window.get("end_s"))


def _generated() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


# ----------------------------------------------------------------------------- run pages


def _limit_band(criteria: list[dict], metrics: tuple[str, ...], end: float, scale: float = 1.0):
    bands = []
    for c in criteria:
        if c["metric"] in metrics and c["limit"] is not None:
            start = c.get("start_s", 0.0) or 0.0
            stop = c.get("end_s") or end
            limit = c["limit"] * scale
            label = f"{c['id']}: ±{setting(c['limit'])} {c.get('unit', '')}".strip()
            bands.append(Band(start, stop, -limit, limit, label))
    return bands


CHART_COLUMNS = (
    "time_s",
    "torque_ref_Nm",
    "torque_load_Nm",
    "torque_meas_Nm",
    "theta_cmd_rad",
    "theta_a_rad",
    "theta_a_meas_rad",
    "u_V",
)
# the flight conditions, charted when the run has them (finite; runs stored before have none)
FLIGHT_CHARTS = (  # column, title, axis label, factor from SI
    ("mach", "Flight: Mach number", "Mach", 1.0),
    ("airspeed_m_s", "Flight: true air speed", "air speed [m/s]", 1.0),
    ("altitude_m", "Flight: altitude", "altitude [m]", 1.0),
    ("alpha_rad", "Flight: angle of attack", "alpha [deg]", DEG_PER_RAD),
    ("dynamic_pressure_Pa", "Flight: dynamic pressure", "q [kPa]", 1e-3),
    ("hinge_moment_coeff", "Flight: hinge-moment coefficient", "C_h", 1.0),
)


def flight_charts(signals: pd.DataFrame) -> list[Chart]:
    """A chart for each flight condition the run has (its column present and finite)."""
    t = signals["time_s"].to_numpy()
    charts = []
    for column, title, label, factor in FLIGHT_CHARTS:
        if column not in signals.columns:
            continue
        values = signals[column].to_numpy()
        if values.size and np.isfinite(values).all():
            charts.append(Chart(title, "time [s]", label, [Series(t, values * factor, label)]))
    return charts


def compared_signals(record: dict[str, Any], columns: Any) -> list[str]:
    """The signals a run's baseline criteria compare, among ``columns``, that are not charted
    anyway (:data:`CHART_COLUMNS`): read to chart them with their bands."""
    names = [c["baseline"]["signal"] for c in record.get("criteria", []) if c.get("baseline")]
    return [n for n in dict.fromkeys(names) if n in columns and n not in CHART_COLUMNS]


def baseline_charts(signals: pd.DataFrame, criteria: list[dict[str, Any]]) -> list[Chart]:
    """A chart for each baseline criterion whose band can be drawn: the run's signal, the
    baseline's and the band's edges."""
    charts = []
    for cid, band in drawable_bands(criteria).items():
        if band.signal not in signals.columns or band.time_s.size == 0:
            continue
        criterion = next(c for c in criteria if c["id"] == cid)
        accepted = criterion["baseline"]
        unit = criterion.get("unit", "")
        worst = [(criterion["time_s"], f"{cid} worst")] if criterion.get("time_s") else []
        charts.append(
            Chart(
                f"{cid}: {band.signal} against baseline {Path(accepted['folder']).name}",
                "time [s]",
                f"{band.signal} [{unit}]",
                [
                    Series(signals["time_s"].to_numpy(), signals[band.signal].to_numpy(), "run"),
                    Series(band.time_s, band.baseline, "baseline", dashed=True),
                    Series(band.time_s, band.lower, "band: lower edge", color="#999999"),
                    Series(band.time_s, band.upper, "band: upper edge", color="#999999"),
                ],
                vlines=worst,
            )
        )
    return charts


def run_charts(signals: pd.DataFrame, record: dict[str, Any], spec: dict[str, Any]) -> list[str]:
    """The run page's plots: torque, torque error with limits, position, position error, effort,
    and the flight conditions the run has."""
    column = {name: signals[name].to_numpy() for name in CHART_COLUMNS}
    t = column["time_s"]
    end = float(t[-1]) if t.size else 0.0
    by_id = {c["id"]: c for c in spec.get("criteria", [])}
    criteria = [{**by_id.get(c["id"], {}), **c} for c in record.get("criteria", [])]
    worst = [
        (c["time_s"], f"{c['id']} worst")
        for c in criteria
        if c.get("time_s") is not None and c["verdict"] != PASS
    ]
    # a measured run has the rig's readings only, and its model check's beside them
    measured = bool(record.get("measured"))
    torque, angle = (
        ("torque_meas_Nm", "theta_a_meas_rad") if measured else ("torque_load_Nm", "theta_a_rad")
    )
    label = " measured" if measured else ""
    model = {
        q: signals[f"model_{q}"].to_numpy() for q in (torque, angle) if f"model_{q}" in signals
    }
    torque_error = column[torque] - column["torque_ref_Nm"]
    peak = (float(np.max(np.abs(column["torque_ref_Nm"]))) if t.size else 0.0) or 1.0
    bands = _limit_band(criteria, ("torque_max_Nm", "surplus_peak_Nm"), end)
    bands += _limit_band(criteria, ("torque_max_pct",), end, peak / 100.0)
    deg = DEG_PER_RAD
    charts = [
        Chart(
            "Torque: reference and load",
            "time [s]",
            "torque [Nm]",
            [
                Series(t, column["torque_ref_Nm"], "T_r", dashed=True),
                Series(t, column[torque], f"T_L{label}"),
                *([Series(t, model[torque], "T_L model")] if torque in model else []),
            ],
            vlines=worst,
        ),
        Chart(
            "Torque error and its limits",
            "time [s]",
            "T_L - T_r [Nm]",
            [Series(t, torque_error, f"T_L{label} - T_r")],
            bands=bands,
            vlines=worst,
        ),
        Chart(
            "Actuator: command and position",
            "time [s]",
            "angle [deg]",
            [
                Series(t, column["theta_cmd_rad"] * deg, "theta_cmd", dashed=True),
                Series(t, column[angle] * deg, f"theta_a{label}"),
                *([Series(t, model[angle] * deg, "theta_a model")] if angle in model else []),
            ],
            vlines=worst,
        ),
        Chart(
            "Position error and its limits",
            "time [s]",
            "theta_a - theta_cmd [deg]",
            [Series(t, (column[angle] - column["theta_cmd_rad"]) * deg, "error")],
            bands=_limit_band(criteria, ("position_max_deg",), end),
            vlines=worst,
        ),
        Chart("Controller effort", "time [s]", "u [V]", [Series(t, column["u_V"], "u")]),
        *flight_charts(signals),
        *baseline_charts(signals, criteria),
    ]
    return [render(chart) for chart in charts]


def render_run_page(
    folder: Path, campaign: str, record: dict[str, Any], signals: pd.DataFrame | None = None
) -> None:
    """``runs/<id>/index.html`` of one run.

    ``signals`` (the stored rows, at least :data:`CHART_COLUMNS`, and the flight
    columns it has) saves reading them back from the run's signals file.
    """
    run_dir = folder / "runs" / record["id"]
    spec_file = verified_run_file(run_dir, record, "spec.json")
    spec = read_json(spec_file) if spec_file else {}
    stored = verified_run_file(run_dir, record, SIGNALS_FILE) if signals is None else None
    if stored is not None:
        present = set(pq.read_schema(stored).names)
        flown = [c for c, *_ in FLIGHT_CHARTS if c in present]  # files of format 2 have none
        compared = compared_signals(record, present)
        signals = pd.read_parquet(stored, columns=[*CHART_COLUMNS, *flown, *compared])
        model = verified_run_file(run_dir, record, MODEL_FILE)
        if model is not None:  # a measured run's model check, shown over its log
            overlay = pd.read_parquet(model, columns=list(MODEL_OVERLAYS))
            signals = signals.join(overlay.add_prefix("model_"))
    charts = [] if signals is None else run_charts(signals, record, spec)
    criteria = [
        {
            **c,
            "value_text": number(c["value"], c["unit"]),
            "limit_text": _limit_text(c["metric"], c["limit"], c["unit"]),
            "margin_text": number(c["margin"], c["unit"]),
            "time_text": number(c.get("time_s")),
        }
        for c in record.get("criteria", [])
    ]
    parameters = [("seed", str(record["seed"]))] + [
        (k, setting(v)) for k, v in sorted(record.get("parameters", {}).items())
    ]
    parameters += _flatten({k: v for k, v in spec.items() if k not in ("criteria",)})
    html = (
        _environment()
        .get_template("run.html")
        .render(
            campaign=campaign,
            run=record,
            criteria=criteria,
            failed=[c for c in criteria if c["verdict"] == FAIL and c.get("time_s") is not None],
            charts=charts,
            parameters=parameters,
            measured=measured_page(record.get("measured")),
            recording=(run_dir / RECORDING_FILE).is_file(),
            layout=layout_file(folder, campaign).is_file(),  # older outputs have none
            view_command=f"qualify view {folder} --run {record['id']}",
            version=__version__,
            generated=_generated(),
        )
    )
    _write(run_dir / "index.html", html, durable=False)  # rendered again by `qualify report`


# ----------------------------------------------------------------------------- campaign page


def _has_detail(run: dict[str, Any]) -> bool:
    """Whether a run kept its detail (its page among it; records before the keep policy
    did)."""
    return run.get("detail", "full") == "full"


def _artifact(name: str) -> bool:
    """Whether a file of this name is listed: not a page, not hidden (the envelopes' state)."""
    return not name.startswith(".") and not name.endswith(".html")


def _manifest(folder: Path, known: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Every artifact with size and SHA-256; ``known`` hashes (from the workers) are reused
    when the file still has the recorded size."""
    # os.scandir and strings: Path.rglob and sorting Paths took 0.5 s of the page's 1.6 s at
    # 3000 runs (this walk 0.2 s, mostly hashing each run's result.json)
    found = []  # (path relative to the folder, size)
    pending = [""]
    while pending:
        at = pending.pop()
        try:
            entries = list(os.scandir(folder / at))
        except OSError:  # an unreadable folder: skipped, as rglob skips it
            continue
        for entry in entries:
            relative = f"{at}/{entry.name}" if at else entry.name
            try:
                if entry.is_dir() and not entry.is_symlink():  # as rglob: links not walked
                    pending.append(relative)
                elif entry.is_file() and _artifact(entry.name):
                    found.append((relative, entry.stat().st_size))
            except OSError:  # a link loop, a file gone meanwhile: not listed, as before
                continue
    files = []
    for relative, size in sorted(found, key=lambda item: item[0].split("/")):  # as Paths sort
        entry = known.get(relative)
        if entry is not None and entry["size"] == size:
            sha256 = entry["sha256"]
        else:
            sha256 = sha256_of(folder / relative)
        files.append({"path": relative, "size": size, "sha256": sha256})
    return files


def _bode(document: dict[str, Any]) -> list[str]:
    """Amplitude ratio and phase per run for runs with a sinusoidal torque reference, from
    the frequency response each run's results hold (over its double-ten window)."""
    by_controller: dict[str, list[tuple[float, float, float]]] = {}
    for run in document["runs"]:
        response = run.get("frequency_response")
        if response is None:
            continue
        by_controller.setdefault(run["parameters"].get("controller", "run"), []).append(
            (response["frequency_Hz"], response["gain"], response["phase_deg"])
        )
    if not by_controller:
        return []
    gains, phases = [], []
    for name, points in by_controller.items():
        points.sort(key=lambda point: point[0])  # Monte Carlo draws share frequencies
        f, gain, phase = (np.array(column) for column in zip(*points, strict=True))
        gains.append(Series(f, gain, name, markers=True))
        phases.append(Series(f, phase, name, markers=True))
    f_all = np.concatenate([s.x for s in gains])
    lo, hi = float(f_all.min()), float(f_all.max())
    return [
        render(
            Chart(
                "Amplitude ratio |T_L / T_r|",
                "frequency [Hz]",
                "ratio",
                gains,
                bands=[Band(lo, hi, 0.9, 1.1, "double-ten: ±10 %")],
                log_x=True,
            )
        ),
        render(
            Chart(
                "Phase of T_L / T_r",
                "frequency [Hz]",
                "phase [deg]",
                phases,
                bands=[Band(lo, hi, -10.0, 10.0, "double-ten: ±10 deg")],
                log_x=True,
            )
        ),
    ]


def _results(folder: Path) -> dict[str, Any]:
    return read_results(folder / "results.json")


def _selection_text(selection: dict[str, Any]) -> str:
    """A criterion's ``applies_to`` in words: ``load torque_reference; controller afsmc or
    smc`` ('' for every run)."""
    return "; ".join(
        f"{key} {' or '.join(map(setting, v if isinstance(v, list) else [v]))}"
        for key, v in selection.items()
    )


def _error_reason(record: dict[str, Any]) -> str:
    """Why a run is in error: it did not complete, or criteria could not be evaluated."""
    if record.get("error"):
        return f"did not complete: {record['error']}"
    return "; ".join(
        f"{c['id']}: {c['message']}" for c in record["criteria"] if c["verdict"] == ERROR
    )


def _rig_source(document: dict[str, Any]) -> str:
    """The rig preset the campaign started from, and whether it set parameters on it."""
    source = document["configuration"]["rig_source"]
    preset = (
        Path(source["from"]).name
        if source["from"]
        else "the default rig (the values of rigs/seed_rig.yaml)"
    )
    overrides = source["set"]
    return preset + (
        f", with {len(overrides)} parameter(s) set by the campaign" if overrides else ""
    )


def render_run_pages(folder: Path, jobs: int = 1, missing_only: bool = False) -> None:
    """Every run's page (or only those not written yet), on ``jobs`` processes; a run that
    kept no detail (``detail: summary``, :mod:`qualify.run.keep`) has none."""
    document = _results(folder)
    runs = [r for r in document["runs"] if _has_detail(r)]
    if missing_only:
        runs = [r for r in runs if not (folder / "runs" / r["id"] / "index.html").is_file()]
    pages = [(folder, document["campaign"]["name"], r) for r in runs]
    map_in_workers(render_run_page, pages, jobs, serial_below=9)


def render_campaign_report(folder: Path, jobs: int = 1) -> Path:
    """Render a campaign's report and its run pages from its stored results."""
    render_run_pages(folder, jobs)
    return render_campaign_page(folder)


def _criterion_values(runs: list[dict[str, Any]], criterion: str) -> list[float | None]:
    """A criterion's value in each run (None where it has none: an error, not evaluated)."""
    values = []
    for r in runs:
        c = next((c for c in r.get("criteria", []) if c["id"] == criterion), None)
        values.append(None if c is None else c["value"])
    return values


def _parameter_cell(value: Any) -> tuple[str, float | None]:
    """A parameter's text and, for a number, its sort key."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return number(value), float(value)
    return ("" if value is None else setting(value)), None


def _ascending(keys: list[float | None]) -> list[int]:
    """The positions of the rows with a key, by increasing key (ties: run order)."""
    return sorted((i for i, key in enumerate(keys) if key is not None), key=lambda i: (keys[i], i))


def _run_matrix(
    runs: list[dict[str, Any]], statistics: list[dict[str, Any]], dispersed: list[str]
) -> dict[str, Any]:
    """The run matrix: run, the parameters that vary (the matrix's), verdict, each criterion's
    value, then the dispersed (Monte Carlo) parameters, a group the reader can fold away.
    Parameters with one value in every run (of several) are said once above the table.

    The page renders it from ``data`` (one page of rows at a time, filtered and sorted in
    the browser): ``rows``, a row per run ``[verdict's first letter, has a page (0/1), cell,
    ...]`` (every column's but the verdict's), a cell its text or, for a criterion the run
    does not pass, ``[text, verdict]``; ``orders``, for each numeric column, the rows that
    have a value by increasing value (so sorting is exact whatever the text shows; the page
    puts the rows without one last, either way)."""
    names = sorted({k for r in runs for k in r.get("parameters", {})})
    values = {p: [r.get("parameters", {}).get(p) for r in runs] for p in names}
    common = [
        (p, setting(values[p][0]))
        for p in names
        if p not in dispersed and len(runs) > 1 and all(v == values[p][0] for v in values[p])
    ]
    varying = [p for p in names if p not in dispersed and p not in dict(common)]
    folded = [p for p in dispersed if p in values]
    columns = (
        [{"header": "run", "cls": ""}]
        + [{"header": p, "cls": ""} for p in varying]
        + [{"header": "verdict", "cls": ""}]
        + [{"header": f"{s['id']} [{s['unit']}]", "cls": "num"} for s in statistics]
        + [{"header": p, "cls": "dispersed"} for p in folded]
    )
    rows, keys = [], []
    for i, r in enumerate(runs):
        by_id = {c["id"]: c for c in r.get("criteria", [])}
        cells: list[Any] = [r["id"]]
        row_keys: list[float | None] = [None]
        for p in varying:
            text, key = _parameter_cell(values[p][i])
            cells.append(text)
            row_keys.append(key)
        for s in statistics:
            c = by_id.get(s["id"])
            if c is None or c["value"] is None:
                cells.append([MISSING, ERROR if r["verdict"] == ERROR else ""])
                row_keys.append(None)
            else:
                text = number(c["value"])
                cells.append(text if c["verdict"] == PASS else [text, c["verdict"]])
                row_keys.append(float(c["value"]))
        for p in folded:
            text, key = _parameter_cell(values[p][i])
            cells.append(text)
            row_keys.append(key)
        rows.append([r["verdict"][0], int(_has_detail(r)), *cells])
        keys.append(row_keys)
    verdict_column = 1 + len(varying)
    orders = {}
    for k, column in enumerate(zip(*keys, strict=True) if keys else []):
        if any(key is not None for key in column):
            orders[str(k if k < verdict_column else k + 1)] = _ascending(list(column))
    return {
        "columns": columns,
        "data": {
            "rows": rows,
            "orders": orders,
            "page_size": MATRIX_PAGE_ROWS,
            "verdict_column": verdict_column,
        },
        "common": common,
        "dispersed": folded,
    }


def _envelope_charts(folder: Path, document: dict[str, Any]) -> list[str]:
    """Each enveloped signal's min / p5 / p50 / p95 / max over the runs (envelopes.parquet),
    with the worst run of each criterion overlaid from its stored signals (when it kept them)."""
    path = folder / ENVELOPES_FILE
    if not path.is_file():
        return []
    table = pd.read_parquet(path)
    by_id = {r["id"]: r for r in document["runs"]}
    worst: dict[str, list[str]] = {}  # run -> the criteria it is the worst of
    for s in document["statistics"]:
        run = by_id.get(s.get("worst_run") or "")
        if run is not None and _has_detail(run):
            worst.setdefault(run["id"], []).append(s["id"])
    overlays = {}
    for run_id in worst:
        stored = verified_run_file(folder / "runs" / run_id, by_id[run_id], SIGNALS_FILE)
        if stored is not None:
            columns = sorted({c for e in ENVELOPED for c in (e.column, e.minus) if c} | {"time_s"})
            overlays[run_id] = pd.read_parquet(stored, columns=columns)
    charts = []
    for e in ENVELOPED:
        rows = table[table.signal == e.name]
        if rows.empty:
            continue
        title, factor = f"{e.what} {e.label}", e.factor
        t = rows.time_s.to_numpy()
        series = [
            _thinned(t, rows[q].to_numpy() * factor, q, dashed=q in ("min", "max"), color=color)
            for q, color in zip(
                STATISTICS, ("#888888", "#5a7fb0", "#1f5fa8", "#5a7fb0", "#888888"), strict=True
            )
        ]
        for k, (run_id, signals) in enumerate(overlays.items()):
            values = signals[e.column].to_numpy()
            if e.minus is not None:
                values = values - signals[e.minus].to_numpy()
            label = f"{run_id} (worst {', '.join(worst[run_id])})"
            t_run = signals.time_s.to_numpy()
            series.append(_thinned(t_run, values * factor, label, color=PALETTE[1 + k % 5]))
        charts.append(
            render(Chart(title, "time [s]", title.rsplit(" ", 1)[-1].strip("[]"), series))
        )
    return charts


def _thinned(x: np.ndarray, y: np.ndarray, label: str, **style: Any) -> Series:
    """A series of at most about :data:`ENVELOPE_POINTS` points, each bucket's extremes kept."""
    keep = minmax_indices(y, max(3, math.ceil(2 * y.size / ENVELOPE_POINTS)))
    return Series(x[keep], y[keep], label, **style)


def _drawn(verdicts: list[str]) -> list[int]:
    """The runs a scatter draws (all of at most :data:`SCATTER_POINTS`; else every run that
    does not pass, then a deterministic sample of the others); rho is over every run."""
    if len(verdicts) <= SCATTER_POINTS:
        return list(range(len(verdicts)))
    failing = [i for i, v in enumerate(verdicts) if v != PASS][:SCATTER_POINTS]
    passing = [i for i, v in enumerate(verdicts) if v == PASS]
    room = SCATTER_POINTS - len(failing)
    chosen = ranked_sample(0, [str(i) for i in passing], room, "scatter")
    return sorted(failing + [passing[k] for k in chosen])


def _rho_cell(c: Correlation) -> str:
    shape = away_text(c)
    return rho_text(c.rho) + (f", {shape}" if shape else "")


def _sensitivity(
    runs: list[dict[str, Any]], statistics: list[dict[str, Any]], dispersed: list[str]
) -> dict[str, Any]:
    """Each criterion's metric against each dispersed parameter: Spearman's rho, the most
    sensitive parameter in words, and a scatter per pair with the limit drawn."""
    parameters = {p: [r.get("parameters", {}).get(p) for r in runs] for p in dispersed}
    values = {p: finite_values(v) for p, v in parameters.items()}  # once, for every criterion
    cells = cell_codes(
        [
            tuple(
                sorted(
                    (k, repr(v)) for k, v in r.get("parameters", {}).items() if k not in dispersed
                )
            )
            for r in runs
        ],
        len(runs),
    )
    criteria = []
    for s in statistics:
        metric = _criterion_values(runs, s["id"])
        verdicts = [
            next((c["verdict"] for c in r.get("criteria", []) if c["id"] == s["id"]), ERROR)
            for r in runs
        ]
        metric_values = finite_values(metric)
        correlations = [rank_correlation(p, metric_values, values[p], cells) for p in dispersed]
        drawn = _drawn(verdicts)
        shown = "" if len(drawn) == len(runs) else f" ({len(drawn)} of {len(runs)} runs drawn)"
        charts = []
        for correlation in correlations:
            x = parameters[correlation.parameter]
            groups = []
            for verdict, color in ((PASS, PALETTE[0]), (FAIL, PALETTE[1])):
                chosen = [
                    (float(x[i]), float(metric[i]))
                    for i in drawn
                    if verdicts[i] == verdict and x[i] is not None and metric[i] is not None
                ]
                if chosen:
                    xs, ys = (np.array(column) for column in zip(*chosen, strict=True))
                    groups.append(Series(xs, ys, f"{verdict} ({len(chosen)})", color=color))
            charts.append(
                scatter(
                    f"{s['id']}: rho {_rho_cell(correlation)}{shown}",
                    correlation.parameter,
                    f"{s['metric']} [{s['unit']}]",
                    groups,
                    s["limit"],
                    f"limit {_limit_text(s['metric'], s['limit'], s['unit'])}",
                )
            )
        defined = [c for c in correlations if c.rho is not None]
        top = max(defined, key=lambda c: c.dependence).parameter if defined else None
        criteria.append(
            {
                "id": s["id"],
                "metric": s["metric"],
                "runs": max((c.runs for c in correlations), default=0),
                "sentence": sentence(s["id"], correlations),
                "rho": {c.parameter: c for c in correlations},
                "top": top,
                "charts": charts,
            }
        )
    rows = [
        {
            "parameter": p,
            "cells": [
                {
                    "text": _rho_cell(c["rho"][p]),
                    "title": c["rho"][p].reason,
                    "top": c["top"] == p,
                }
                for c in criteria
            ],
        }
        for p in dispersed
    ]
    n = max((c["runs"] for c in criteria), default=0)
    chance = chance_level(n, len(set(cells)))
    return {
        "parameters": dispersed,
        "criteria": criteria,
        "rows": rows,
        "runs": n,
        "cells": len(set(cells)),
        "chance": None if chance is None else f"{chance:.2f}",
    }


def render_campaign_page(folder: Path) -> Path:
    """The campaign's index.html and manifest.html (run pages rendered separately)."""
    document = _results(folder)
    name = document["campaign"]["name"]
    runs = document["runs"]

    criteria = {c["id"]: c for c in document["criteria"]}
    statistics = []
    for s in document["statistics"]:
        c = criteria[s["id"]]
        sense = METRICS[s["metric"]].sense
        worst = s.get("worst")
        margin = (
            None
            if worst is None
            else (s["limit"] - worst if sense == "max" else worst - s["limit"])
        )
        window = c["window"]
        confidence = 100 * s["yield_confidence"]
        yield_text = (
            f"{s['yield_pct']:.1f} % (lower bound {s['yield_lower_bound_pct']:.1f} % "
            f"at {confidence:g} % confidence)"
        )
        if s["min_yield_pct"] is not None:
            judged = "lower bound" if s["judged_on"] == "lower_bound" else "observed yield"
            yield_text += f"; {judged} ≥ {s['min_yield_pct']:g} % required"
        statistics.append(
            {
                **s,
                "yield_text": yield_text,
                "requirement": c.get("requirement", ""),
                "sense_words": "upper limit" if sense == "max" else "lower limit",
                "limit_text": _limit_text(s["metric"], s["limit"], s["unit"]),
                "window": _window_text(window),
                "applies_to": _selection_text(c.get("applies_to") or {}),
                "worst_text": number(worst, s["unit"])
                + (f" ({s['worst_run']})" if s.get("worst_run") else ""),
                "margin_text": number(margin, s["unit"]),
                "reading": c.get("reading", "true"),  # results written before readings: true
            }
        )
    monte_carlo = document.get("configuration", {}).get("monte_carlo") or {}
    dispersed = sorted(monte_carlo.get("dispersions") or {})
    matrix = _run_matrix(runs, statistics, dispersed)
    histograms = []
    review: dict[str, Any] | None = None
    if len(runs) > 1 and monte_carlo:
        for s in statistics:
            values = np.array(
                [v for v in _criterion_values(runs, s["id"]) if v is not None], dtype=float
            )
            title = f"{s['id']}: {s['metric']} (yield {s['yield_pct']:.1f} %)"
            histograms.append(
                histogram(values, s["limit"], title, f"{s['metric']} [{s['unit']}]", unit=s["unit"])
            )
        review = _sensitivity(runs, statistics, dispersed) if dispersed else None
    provenance = document["provenance"]
    provenance_rows = [
        (k, v) for k, v in _flatten({k: v for k, v in provenance.items() if k != "judgements"})
    ]
    configuration = [
        {"title": title, "rows": _flatten(document.get("configuration", {}).get(key) or {})}
        for key, title in (
            ("simulation", "Solver, rates and actuator mode"),
            ("rig", "Rig and actuator under test"),
            ("controllers", "Torque controllers"),
            ("loads", "Load calculators"),
            ("profiles", "Profiles"),
            ("torque_reference", "Torque reference"),
            ("matrix", "Run matrix"),
            ("monte_carlo", "Monte Carlo"),
        )
        if document.get("configuration", {}).get(key) is not None
    ]
    known = {
        f"runs/{r['id']}/{file}": entry for r in runs for file, entry in r.get("files", {}).items()
    }
    if document.get("recording"):  # hashed as it was written
        known[document["recording"]["file"]] = document["recording"]
    manifest = _manifest(folder, known)
    total = sum(f["size"] for f in manifest)
    env = _environment()
    report_id = f"{name}-{provenance['campaign_sha256'][:8]}-{provenance['date_utc'][:10]}"
    rig = document.get("configuration", {}).get("rig")
    idealised = idealisations(Rig.model_validate(rig)) if rig is not None else []
    html = env.get_template("campaign.html").render(
        campaign=document["campaign"],
        report_id=report_id,
        provenance=provenance,
        provenance_rows=provenance_rows,
        verdict=document["verdict"],
        verdict_words=_VERDICT_WORDS[document["verdict"]].format(
            errors=document["counts"][ERROR], runs=len(runs)
        ),
        judgements=provenance.get("judgements", []),
        limits_as_simulated=provenance["simulated_under"]["campaign_sha256"]
        != provenance["campaign_sha256"],
        inputs=document["inputs"],
        measured_runs=sum(bool(r.get("measured")) for r in runs),
        log_files=[f for f in document["inputs"] if f["role"] == "log"],
        rig_source=_rig_source(document),
        counts=document["counts"],
        statistics=statistics,
        runs=runs,
        matrix=matrix,
        histograms=histograms,
        sensitivity=review,
        bode=_bode(document),
        envelopes=_envelope_charts(folder, document),
        envelope_sample=(document.get("kept") or {}).get("policy", {}).get("envelope_sample_runs"),
        idealisations=idealised,
        deviations=[
            {"id": r["id"], "reason": _error_reason(r), "page": _has_detail(r)}
            for r in runs
            if r["verdict"] == ERROR
        ],
        deviations_listed=DEVIATIONS_ON_INDEX,
        log_warnings=[
            {
                "id": r["id"],
                "warnings": r["measured"]["warnings"],
                "page": _has_detail(r),
            }
            for r in runs
            if (r.get("measured") or {}).get("warnings")
        ],
        configuration=configuration,
        manifest=manifest[:MANIFEST_ON_INDEX],
        manifest_more=len(manifest) > MANIFEST_ON_INDEX,
        manifest_count=len(manifest),
        manifest_total=f"{total / 1e6:.1f} MB",
        version=__version__,
        generated=_generated(),
    )
    _write(folder / "index.html", html)
    manifest_page = env.get_template("manifest.html").render(
        campaign=name, manifest=manifest, version=__version__, generated=_generated()
    )
    _write(folder / "manifest.html", manifest_page)
    return folder / "index.html"


def render_index(out: Path) -> Path:
    """``<out>/index.html`` listing every campaign folder that has results."""
    campaigns = []
    for results in sorted(out.glob("*/results.json")):
        document = read_json(results)
        campaigns.append(
            {
                "name": document["campaign"]["name"],
                "description": document["campaign"]["description"],
                "verdict": document["verdict"],
                "counts": document["counts"],
                "date": document["provenance"]["date_utc"],
                "link": f"{results.parent.name}/index.html",
            }
        )
    html = (
        _environment()
        .get_template("index.html")
        .render(campaigns=campaigns, version=__version__, generated=_generated())
    )
    _write(out / "index.html", html)
    return out / "index.html"
