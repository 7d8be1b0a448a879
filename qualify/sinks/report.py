"""HTML qualification reports rendered from stored results (never re-simulating).

    <out>/index.html                      every campaign, verdict, counts
    <out>/<campaign>/index.html           cover, criteria, Monte Carlo, run matrix, deviations,
                                          configuration, provenance, manifest, sign-off
    <out>/<campaign>/manifest.html        every artifact with size and SHA-256
    <out>/<campaign>/runs/<id>/index.html one page per run with its plots

Templates live in ``templates/`` (Jinja2, autoescaped), found through
:mod:`qualify.shipped`. Pages need no network: styles, scripts and SVG plots
are inline.
"""

from __future__ import annotations

import datetime as dt
import functools
import math
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
import pandas as pd

from qualify import __version__
from qualify.evaluate.criteria import METRICS
from qualify.evaluate.metrics import phasor
from qualify.io.files import atomic_write, read_json, sha256_of, verified_run_file
from qualify.processes import worker_pool
from qualify.rig.params import Rig, idealisations
from qualify.shipped import TEMPLATES
from qualify.sinks.layout import RECORDING_FILE, layout_file
from qualify.sinks.parquet import SIGNALS_FILE
from qualify.sinks.plots import Band, Chart, Series, histogram, render
from qualify.sinks.results import read_results
from qualify.units import DEG_PER_RAD

MANIFEST_ON_INDEX = 60
_VERDICT_WORDS = {
    "pass": "PASS: all criteria met",
    "fail": "FAIL: criteria not met",
    "error": "ERROR: {errors} of {runs} run(s) did not complete or could not be judged",
}


@functools.cache  # one per process: compiling the templates is most of a small page's time
def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=jinja2.select_autoescape(["html"], default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def _write(path: Path, text: str, durable: bool = True) -> None:
    atomic_write(path, lambda handle: handle.write(text.encode()), durable)


def _num(value: float | None, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a" if value is None else str(value)
    text = f"{value:.4g}"
    return f"{text} {unit}".strip()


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
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return ", ".join(_value_text(item) for item in value) or "none"
    return str(value)


def _limit_text(metric: str, limit: float, unit: str) -> str:
    return f"{'<=' if METRICS[metric].sense == 'max' else '>='} {_num(limit, unit)}"


def _window_text(window: dict[str, Any]) -> str:
    end = window["end_s"] if window["end_s"] is not None else "end"
    return f"{window['start_s']:g} to {end}"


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
            bands.append(Band(start, stop, -limit, limit, f"{c['id']}: +-{c['limit']:g}"))
    return bands


CHART_COLUMNS = ("time_s", "torque_ref_Nm", "torque_load_Nm", "theta_cmd_rad", "theta_a_rad", "u_V")


def run_charts(signals: pd.DataFrame, record: dict[str, Any], spec: dict[str, Any]) -> list[str]:
    """The run page's plots: torque, torque error with limits, position, position error, effort."""
    column = {name: signals[name].to_numpy() for name in CHART_COLUMNS}
    t = column["time_s"]
    end = float(t[-1]) if t.size else 0.0
    by_id = {c["id"]: c for c in spec.get("criteria", [])}
    criteria = [{**by_id.get(c["id"], {}), **c} for c in record.get("criteria", [])]
    worst = [
        (c["time_s"], f"{c['id']} worst")
        for c in criteria
        if c.get("time_s") is not None and c["verdict"] != "pass"
    ]
    torque_error = column["torque_load_Nm"] - column["torque_ref_Nm"]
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
                Series(t, column["torque_load_Nm"], "T_L"),
            ],
            vlines=worst,
        ),
        Chart(
            "Torque error and its limits",
            "time [s]",
            "T_L - T_r [Nm]",
            [Series(t, torque_error, "T_L - T_r")],
            bands=bands,
            vlines=worst,
        ),
        Chart(
            "Actuator: command and position",
            "time [s]",
            "angle [deg]",
            [
                Series(t, column["theta_cmd_rad"] * deg, "theta_cmd", dashed=True),
                Series(t, column["theta_a_rad"] * deg, "theta_a"),
            ],
            vlines=worst,
        ),
        Chart(
            "Position error and its limits",
            "time [s]",
            "theta_a - theta_cmd [deg]",
            [Series(t, (column["theta_a_rad"] - column["theta_cmd_rad"]) * deg, "error")],
            bands=_limit_band(criteria, ("position_max_deg",), end),
            vlines=worst,
        ),
        Chart("Controller effort", "time [s]", "u [V]", [Series(t, column["u_V"], "u")]),
    ]
    return [render(chart) for chart in charts]


def render_run_page(
    folder: Path, campaign: str, record: dict[str, Any], signals: pd.DataFrame | None = None
) -> None:
    """``runs/<id>/index.html`` of one run.

    ``signals`` (the stored rows, at least :data:`CHART_COLUMNS`) saves reading
    them back from the run's signals file.
    """
    run_dir = folder / "runs" / record["id"]
    spec_file = verified_run_file(run_dir, record, "spec.json")
    spec = read_json(spec_file) if spec_file else {}
    stored = verified_run_file(run_dir, record, SIGNALS_FILE) if signals is None else None
    if stored is not None:
        signals = pd.read_parquet(stored, columns=list(CHART_COLUMNS))
    charts = [] if signals is None else run_charts(signals, record, spec)
    criteria = [
        {
            **c,
            "value_text": _num(c["value"], c["unit"]),
            "limit_text": _limit_text(c["metric"], c["limit"], c["unit"]),
            "margin_text": _num(c["margin"], c["unit"]),
            "time_text": _num(c.get("time_s")),
        }
        for c in record.get("criteria", [])
    ]
    parameters = [("seed", str(record["seed"]))] + [
        (k, str(v)) for k, v in sorted(record.get("parameters", {}).items())
    ]
    parameters += _flatten({k: v for k, v in spec.items() if k not in ("criteria",)})
    html = (
        _environment()
        .get_template("run.html")
        .render(
            campaign=campaign,
            run=record,
            criteria=criteria,
            failed=[c for c in criteria if c["verdict"] == "fail" and c.get("time_s") is not None],
            charts=charts,
            parameters=parameters,
            recording=(run_dir / RECORDING_FILE).is_file(),
            layout=layout_file(folder, campaign).is_file(),  # older outputs have none
            view_command=f"qualify view {folder} --run {record['id']}",
            version=__version__,
            generated=_generated(),
        )
    )
    _write(run_dir / "index.html", html, durable=False)  # rendered again by `qualify report`


def _render_run_page_job(args: tuple[str, str, dict[str, Any]]) -> None:
    folder, campaign, record = args
    render_run_page(Path(folder), campaign, record)


# ----------------------------------------------------------------------------- campaign page


def _manifest(folder: Path, known: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Every artifact with size and SHA-256; ``known`` hashes (from the workers) are reused
    when the file still has the recorded size."""
    files = []
    for path in sorted(folder.rglob("*")):
        if not path.is_file() or path.suffix == ".html" or path.name.startswith("."):
            continue
        relative = str(path.relative_to(folder))
        size = path.stat().st_size
        entry = known.get(relative)
        sha256 = entry["sha256"] if entry is not None and entry["size"] == size else sha256_of(path)
        files.append({"path": relative, "size": size, "sha256": sha256})
    return files


def _bode(document: dict[str, Any], folder: Path) -> list[str]:
    """Amplitude ratio and phase per run for campaigns with a sinusoidal torque reference."""
    reference = (document.get("configuration") or {}).get("torque_reference")
    if not reference:
        return []
    # settle as the double-ten criteria do (their window's start)
    starts = [
        c["window"]["start_s"] for c in document["criteria"] if c["metric"].startswith("double_ten")
    ]
    settle_s = min(starts, default=0.0)
    by_controller: dict[str, list[tuple[float, complex]]] = {}
    for run in document["runs"]:
        path = verified_run_file(folder / "runs" / run["id"], run, SIGNALS_FILE)
        spec_path = verified_run_file(folder / "runs" / run["id"], run, "spec.json")
        if path is None or spec_path is None:
            continue
        frequency = read_json(spec_path)["torque_reference"]["frequency_Hz"]
        signals = pd.read_parquet(path)
        window = signals[signals.time_s >= settle_s]
        t = window.time_s.to_numpy()
        ratio = phasor(t, window.torque_meas_Nm.to_numpy(), frequency) / phasor(
            t, window.torque_ref_Nm.to_numpy(), frequency
        )
        by_controller.setdefault(run["parameters"].get("controller", "run"), []).append(
            (frequency, ratio)
        )
    if not by_controller:
        return []
    gains, phases = [], []
    for name, points in by_controller.items():
        points.sort(key=lambda point: point[0])  # Monte Carlo draws share frequencies
        f = np.array([p[0] for p in points])
        h = np.array([p[1] for p in points])
        gains.append(Series(f, np.abs(h), name, markers=True))
        phases.append(Series(f, np.degrees(np.angle(h)), name, markers=True))
    f_all = np.concatenate([s.x for s in gains])
    lo, hi = float(f_all.min()), float(f_all.max())
    return [
        render(
            Chart(
                "Amplitude ratio |T_L / T_r|",
                "frequency [Hz]",
                "ratio",
                gains,
                bands=[Band(lo, hi, 0.9, 1.1, "double-ten: +-10 %")],
                log_x=True,
            )
        ),
        render(
            Chart(
                "Phase of T_L / T_r",
                "frequency [Hz]",
                "phase [deg]",
                phases,
                bands=[Band(lo, hi, -10.0, 10.0, "double-ten: +-10 deg")],
                log_x=True,
            )
        ),
    ]


def _results(folder: Path) -> dict[str, Any]:
    return read_results(folder / "results.json")


def _error_reason(record: dict[str, Any]) -> str:
    """Why a run is in error: it did not complete, or criteria could not be evaluated."""
    if record.get("error"):
        return f"did not complete: {record['error']}"
    return "; ".join(
        f"{c['id']}: {c['message']}" for c in record["criteria"] if c["verdict"] == "error"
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
    """Every run's page (or only those not written yet), on ``jobs`` processes."""
    document = _results(folder)
    runs = document["runs"]
    if missing_only:
        runs = [r for r in runs if not (folder / "runs" / r["id"] / "index.html").is_file()]
    jobs_args = [(str(folder), document["campaign"]["name"], r) for r in runs]
    if jobs > 1 and len(jobs_args) > 8:
        with worker_pool(jobs) as pool:
            list(pool.map(_render_run_page_job, jobs_args, chunksize=16))
    else:
        for job in jobs_args:
            _render_run_page_job(job)


def render_campaign_report(folder: Path, jobs: int = 1) -> Path:
    """Render a campaign's report and its run pages from its stored results."""
    render_run_pages(folder, jobs)
    return render_campaign_page(folder)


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
            yield_text += f"; {judged} >= {s['min_yield_pct']:g} % required"
        statistics.append(
            {
                **s,
                "yield_text": yield_text,
                "requirement": c.get("requirement", ""),
                "sense_words": "upper limit" if sense == "max" else "lower limit",
                "limit_text": _limit_text(s["metric"], s["limit"], s["unit"]),
                "window": _window_text(window),
                "worst_text": _num(worst, s["unit"])
                + (f" ({s['worst_run']})" if s.get("worst_run") else ""),
                "margin_text": _num(margin, s["unit"]),
                "reading": c.get("reading", "true"),  # results written before readings: true
            }
        )
    parameter_names = sorted({k for r in runs for k in r.get("parameters", {})})
    rows = []
    for r in runs:
        by_id = {c["id"]: c for c in r.get("criteria", [])}
        cells = []
        for s in statistics:
            c = by_id.get(s["id"])
            if c is None or c["value"] is None:
                cells.append(
                    {
                        "text": "n/a",
                        "verdict": "error" if r["verdict"] == "error" else "",
                        "sort": "NaN",
                    }
                )
            else:
                cells.append(
                    {"text": f"{c['value']:.4g}", "verdict": c["verdict"], "sort": repr(c["value"])}
                )
        texts = {
            p: (f"{v:.4g}" if isinstance(v, float) else str(v))
            for p, v in r.get("parameters", {}).items()
        }
        rows.append(
            {**r, "cells": cells, "parameter_texts": {p: texts.get(p, "") for p in parameter_names}}
        )
    histograms = []
    if len(runs) > 1 and document.get("configuration", {}).get("monte_carlo"):
        for s in statistics:
            values = np.array(
                [
                    c["value"]
                    for r in runs
                    for c in r.get("criteria", [])
                    if c["id"] == s["id"] and c["value"] is not None
                ],
                dtype=float,
            )
            title = f"{s['id']}: {s['metric']} (yield {s['yield_pct']:.1f} %)"
            histograms.append(histogram(values, s["limit"], title, f"{s['metric']} [{s['unit']}]"))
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
            errors=document["counts"]["error"], runs=len(runs)
        ),
        judgements=provenance.get("judgements", []),
        limits_as_simulated=provenance["simulated_under"]["campaign_sha256"]
        != provenance["campaign_sha256"],
        inputs=document["inputs"],
        rig_source=_rig_source(document),
        counts=document["counts"],
        statistics=statistics,
        runs=rows,
        parameter_names=parameter_names,
        histograms=histograms,
        bode=_bode(document, folder),
        idealisations=idealised,
        deviations=[
            {"id": r["id"], "reason": _error_reason(r)} for r in runs if r["verdict"] == "error"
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
