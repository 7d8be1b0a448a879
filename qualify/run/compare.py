"""Compare two campaign output folders: what changed from A to B, and whether B regresses.

    qualify compare A B [--out DIR] [--margin-tolerance PCT] [--run-pages N]

The comparison is a pure function of the two ``results.json`` documents
(:func:`compare_documents`); reading the folders, the signal overlays of the
changed runs and the HTML are at the edges (:func:`compare_folders`,
:mod:`qualify.sinks.compare_report`). Nothing here reads a field that results
format 2 does not guarantee for every run (criteria values, margins and
verdicts, parameters, files): a campaign measured on a rig rather than
simulated compares the same way.

**B regresses** (exit status 1) when any of these holds:

- the campaign's verdict goes from pass to fail or error;
- a criterion's campaign-level verdict goes from pass to fail or error, or a
  matched run's (same run id) verdict on a criterion does;
- a margin shrinks by more than the tolerance: a criterion's worst margin over
  the runs, or a matched run's margin on a criterion, where the tolerance is
  ``margin_tolerance_pct`` percent of the criterion's limit in B (margins are
  in each metric's unit, so one tolerance fits every criterion only relative
  to its limit);
- a criterion of A is not in B (a criterion that disappeared is not a pass);
- a run of A is not in B (coverage lost).

A criterion only in B and a run only in B are reported, never a regression on
their own; they still count in B's campaign-level verdicts and worst margins. The
Monte Carlo distribution shift is reported (mean, p95, Kolmogorov-Smirnov and
Mann-Whitney p-values), never a regression on its own.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from qualify import __version__
from qualify.errors import OutputError, QualifyError
from qualify.evaluate.criteria import ERROR, FAIL, PASS
from qualify.io.files import finite_number, write_json
from qualify.run.judge import definition, differences
from qualify.sinks.results import now_utc, read_results

COMPARISON_FORMAT = 1  # of comparison.json
COMPARISON_FILE = "comparison.json"
DEFAULT_MARGIN_TOLERANCE_PCT = 1.0
DEFAULT_RUN_PAGES = 50  # changed runs given a page with signal overlays
_MONTE_CARLO_LABEL = re.compile(r"(?:^|-)mc[0-9]{4,}$")  # expand's f"mc{draw:04d}"
_TOOL_KEYS = ("qualify_version", "git_commit", "python", "packages", "plugins")


class ComparisonError(QualifyError):
    """Two folders that cannot be compared (exit status 2)."""


def _simulating_code(provenance: dict[str, Any]) -> str | None:
    """The code_sha256 the runs were simulated by (a judgement since changes the top-level
    one, not this); None for results written before qualify recorded it."""
    return (provenance.get("simulated_under") or {}).get("code_sha256")


def _tool(provenance: dict[str, Any]) -> dict[str, Any]:
    """What of the provenance names the tool the runs came from (``inputs.tool``)."""
    return {
        **{k: provenance.get(k) for k in _TOOL_KEYS},
        "code_sha256": _simulating_code(provenance),
    }


def _delta(a: Any, b: Any) -> float | None:
    a, b = finite_number(a), finite_number(b)
    return None if a is None or b is None else finite_number(b - a)


def _num(value: Any, unit: str = "") -> str:
    number = finite_number(value)
    return "n/a" if number is None else f"{number:.4g} {unit}".strip()


def _not_pass(verdict: str | None) -> bool:
    return verdict in (FAIL, ERROR)


def _margin_shrank(
    margin_a: Any, margin_b: Any, limit_b: Any, tolerance_pct: float
) -> tuple[bool, float | None]:
    """Whether the margin shrank by strictly more than ``tolerance_pct`` % of |limit_b|,
    and by how much (A's margin minus B's, in the metric's unit)."""
    a, b, limit = finite_number(margin_a), finite_number(margin_b), finite_number(limit_b)
    if a is None or b is None:
        return False, None
    shrink = a - b
    allowed = tolerance_pct / 100.0 * abs(limit or 0.0)
    return shrink > allowed, shrink


def _pct_of_limit(amount: float | None, limit: Any) -> float | None:
    limit = finite_number(limit)
    if amount is None or not limit:
        return None
    return 100.0 * amount / abs(limit)


def _shrink_text(by: float | None, limit: Any, unit: str, tolerance_pct: float) -> str:
    share = _pct_of_limit(by, limit)
    of_limit = f", {_num(share)} % of the limit {_num(limit, unit)}" if share is not None else ""
    return (
        f": shrank by {_num(by, unit)}{of_limit}, more than the tolerance of "
        f"{tolerance_pct:g} % of the limit"
    )


# ----------------------------------------------------------------------------- documents


def _checked(document: Any, path: Path) -> dict[str, Any]:
    """The keys the comparison reads, present and of the right kind (a document of format
    2 has them; one edited by hand may not): a clear message rather than a traceback."""
    shapes = {
        "verdict": str,
        "counts": dict,
        "criteria": list,
        "statistics": list,
        "runs": list,
        "campaign": dict,
        "configuration": dict,
        "provenance": dict,
        "inputs": list,
    }
    for key, kind in shapes.items():
        if not isinstance(document.get(key), kind):
            raise OutputError(f"{path}: no {key!r} of the expected kind; run the campaign again")
    lists = ("criteria", "statistics", "inputs")
    if not all(isinstance(item, dict) for key in lists for item in document[key]):
        raise OutputError(f"{path}: criteria, statistics or inputs of another shape")
    if not all(isinstance(c, dict) and "id" in c for c in document["criteria"]):
        raise OutputError(f"{path}: a criterion without an id")
    for run in document["runs"]:
        if not isinstance(run.get("criteria", []), list) or not all(
            isinstance(c, dict) and "id" in c for c in run.get("criteria", [])
        ):
            raise OutputError(f"{path}: run {run['id']}: criteria of another shape")
    if "name" not in document["campaign"] or "seed" not in document["provenance"]:
        raise OutputError(f"{path}: no campaign name or seed")
    return document


def read_pair(a: Path, b: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Both folders' results documents, each in the results format this qualify reads."""
    return tuple(_checked(read_results(f / "results.json"), f / "results.json") for f in (a, b))


def _side(document: dict[str, Any], folder: str) -> dict[str, Any]:
    provenance = document["provenance"]
    return {
        "folder": folder,
        "campaign": document["campaign"]["name"],
        "description": document["campaign"].get("description", ""),
        "verdict": document["verdict"],
        "counts": document["counts"],
        "runs": len(document["runs"]),
        "format_version": document.get("format_version"),
        "qualify_version": provenance.get("qualify_version"),
        "git_commit": provenance.get("git_commit"),
        "code_sha256": _simulating_code(provenance),
        "date_utc": provenance.get("date_utc"),
        "campaign_file": provenance.get("campaign_file"),
        "campaign_sha256": provenance.get("campaign_sha256"),
        "seed": provenance.get("seed"),
        "monte_carlo": bool(document["configuration"].get("monte_carlo")),
    }


def _criterion_summary(document: dict[str, Any], cid: str) -> dict[str, Any]:
    """One criterion as one campaign judged it: definition, verdict, worst value and margin,
    yield, spread."""
    definition_ = next(c for c in document["criteria"] if c["id"] == cid)
    statistic = next((s for s in document["statistics"] if s.get("id") == cid), {})
    results = [c for r in document["runs"] for c in r.get("criteria", []) if c["id"] == cid]
    margins = [m for m in (finite_number(c.get("margin")) for c in results) if m is not None]
    unit = statistic.get("unit") or next((c.get("unit") for c in results if c.get("unit")), "")
    return {
        "metric": definition_.get("metric"),
        "unit": unit,
        "requirement": definition_.get("requirement", ""),
        "limit": finite_number(definition_.get("limit")),
        "window": definition_.get("window"),
        "reading": definition_.get("reading"),
        "min_yield_pct": definition_.get("min_yield_pct"),
        "verdict": statistic.get("verdict", ERROR),
        "worst": finite_number(statistic.get("worst")),
        "worst_run": statistic.get("worst_run"),
        "worst_margin": min(margins) if margins else None,
        "yield_pct": finite_number(statistic.get("yield_pct")),
        "yield_lower_bound_pct": finite_number(statistic.get("yield_lower_bound_pct")),
        "runs": statistic.get("runs", len(results)),
        "passed": statistic.get("passed"),
        "errored": statistic.get("errored"),
        "mean": finite_number(statistic.get("mean")),
        "p95": finite_number(statistic.get("p95")),
    }


def _regression(kind: str, message: str, criterion: str | None = None, run: str | None = None):
    return {"kind": kind, "criterion": criterion, "run": run, "message": message}


def compare_criteria(
    a: dict[str, Any], b: dict[str, Any], tolerance_pct: float
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Each criterion of A or B side by side (A's order, then B's new ones), and the
    campaign-level regressions among them."""
    ids_a = [c["id"] for c in a["criteria"]]
    ids_b = [c["id"] for c in b["criteria"]]
    rows, regressions = [], []
    for cid in [*ids_a, *(i for i in ids_b if i not in ids_a)]:
        side_a = _criterion_summary(a, cid) if cid in ids_a else None
        side_b = _criterion_summary(b, cid) if cid in ids_b else None
        row: dict[str, Any] = {
            "id": cid,
            "in": "both" if side_a and side_b else ("a" if side_a else "b"),
            "a": side_a,
            "b": side_b,
            "verdict_changed": False,
            "limit_changed": False,
            "worst_delta": None,
            "margin_delta": None,
            "margin_delta_pct_of_limit": None,
            "yield_delta_pct": None,
            "regression": False,
        }
        if side_a is None:
            rows.append(row)
            continue
        if side_b is None:
            row["regression"] = True
            regressions.append(
                _regression(
                    "criterion_removed",
                    f"{cid}: in A ({side_a['verdict']}), not judged in B",
                    criterion=cid,
                )
            )
            rows.append(row)
            continue
        unit = side_b["unit"]
        row.update(
            verdict_changed=side_a["verdict"] != side_b["verdict"],
            limit_changed=side_a["limit"] != side_b["limit"]
            or side_a["metric"] != side_b["metric"],
            worst_delta=_delta(side_a["worst"], side_b["worst"]),
            margin_delta=_delta(side_a["worst_margin"], side_b["worst_margin"]),
            yield_delta_pct=_delta(side_a["yield_pct"], side_b["yield_pct"]),
        )
        row["margin_delta_pct_of_limit"] = _pct_of_limit(row["margin_delta"], side_b["limit"])
        if side_a["verdict"] == PASS and _not_pass(side_b["verdict"]):
            row["regression"] = True
            regressions.append(
                _regression(
                    "criterion_verdict",
                    f"{cid}: {side_a['verdict']} -> {side_b['verdict']} (worst "
                    f"{_num(side_a['worst'], unit)} -> {_num(side_b['worst'], unit)}, limit "
                    f"{_num(side_a['limit'], unit)} -> {_num(side_b['limit'], unit)})",
                    criterion=cid,
                )
            )
        shrank, by = _margin_shrank(
            side_a["worst_margin"], side_b["worst_margin"], side_b["limit"], tolerance_pct
        )
        if shrank:
            row["regression"] = True
            regressions.append(
                _regression(
                    "criterion_margin",
                    f"{cid}: worst margin {_num(side_a['worst_margin'], unit)} -> "
                    f"{_num(side_b['worst_margin'], unit)}"
                    + _shrink_text(by, side_b["limit"], unit, tolerance_pct),
                    criterion=cid,
                )
            )
        rows.append(row)
    return rows, regressions


def _run_criterion(result: dict[str, Any] | None) -> dict[str, Any] | None:
    if result is None:
        return None
    return {
        "value": finite_number(result.get("value")),
        "limit": finite_number(result.get("limit")),
        "margin": finite_number(result.get("margin")),
        "verdict": result.get("verdict"),
        "unit": result.get("unit", ""),
        "message": result.get("message", ""),
    }


def _same_result(a: dict[str, Any] | None, b: dict[str, Any] | None) -> bool:
    keys = ("value", "limit", "margin", "verdict")
    return a is not None and b is not None and all(a[k] == b[k] for k in keys)


def compare_run(
    run_a: dict[str, Any], run_b: dict[str, Any], tolerance_pct: float
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """One matched run: its verdicts, each criterion's value and margin in A and B with the
    deltas, what changed in its inputs, and its regressions."""
    rid = run_a["id"]
    by_a = {c["id"]: c for c in run_a.get("criteria", [])}
    by_b = {c["id"]: c for c in run_b.get("criteria", [])}
    ids = [*by_a, *(i for i in by_b if i not in by_a)]
    criteria, regressions = [], []
    for cid in ids:
        ca, cb = _run_criterion(by_a.get(cid)), _run_criterion(by_b.get(cid))
        entry = {
            "id": cid,
            "a": ca,
            "b": cb,
            "value_delta": None,
            "margin_delta": None,
            "margin_delta_pct_of_limit": None,
            "verdict_changed": (ca or {}).get("verdict") != (cb or {}).get("verdict"),
            "regression": False,
        }
        if ca is not None and cb is not None:
            entry["value_delta"] = _delta(ca["value"], cb["value"])
            entry["margin_delta"] = _delta(ca["margin"], cb["margin"])
            entry["margin_delta_pct_of_limit"] = _pct_of_limit(entry["margin_delta"], cb["limit"])
            unit = cb["unit"]
            if ca["verdict"] == PASS and _not_pass(cb["verdict"]):
                entry["regression"] = True
                why = f": {cb['message']}" if cb["message"] else ""
                regressions.append(
                    _regression(
                        "run_criterion_verdict",
                        f"run {rid} {cid}: {ca['verdict']} -> {cb['verdict']} (value "
                        f"{_num(ca['value'], unit)} -> {_num(cb['value'], unit)}, limit "
                        f"{_num(ca['limit'], unit)} -> {_num(cb['limit'], unit)}){why}",
                        criterion=cid,
                        run=rid,
                    )
                )
            shrank, by = _margin_shrank(ca["margin"], cb["margin"], cb["limit"], tolerance_pct)
            if shrank:
                entry["regression"] = True
                regressions.append(
                    _regression(
                        "run_criterion_margin",
                        f"run {rid} {cid}: margin {_num(ca['margin'], unit)} -> "
                        f"{_num(cb['margin'], unit)}"
                        + _shrink_text(by, cb["limit"], unit, tolerance_pct),
                        criterion=cid,
                        run=rid,
                    )
                )
        criteria.append(entry)
    verdict_a, verdict_b = run_a.get("verdict"), run_b.get("verdict")
    if verdict_a == PASS and _not_pass(verdict_b) and not regressions:
        why = f": {run_b['error']}" if run_b.get("error") else ""
        regressions.append(
            _regression("run_verdict", f"run {rid}: {verdict_a} -> {verdict_b}{why}", run=rid)
        )
    changed = (
        verdict_a != verdict_b
        or run_a.get("error") != run_b.get("error")
        or list(by_a) != list(by_b)
        or not all(_same_result(e["a"], e["b"]) for e in criteria)
    )
    record = {
        "id": rid,
        "verdict": {"a": verdict_a, "b": verdict_b},
        "error": {"a": run_a.get("error"), "b": run_b.get("error")},
        "changed": changed,
        "regression": bool(regressions),
        "inputs_changed": run_a.get("inputs_sha256") != run_b.get("inputs_sha256"),
        "parameters": differences(run_a.get("parameters", {}), run_b.get("parameters", {})),
        "criteria": criteria,
        "page": None,
    }
    return record, regressions


def compare_runs(
    a: dict[str, Any], b: dict[str, Any], tolerance_pct: float
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The runs matched by id (A's order), those only in A or only in B, and the
    regressions of the matched runs (and one for the runs B lost)."""
    by_b = {r["id"]: r for r in b["runs"]}
    ids_a = {r["id"] for r in a["runs"]}
    matched, regressions = [], []
    for run in a["runs"]:
        if run["id"] in by_b:
            record, found = compare_run(run, by_b[run["id"]], tolerance_pct)
            matched.append(record)
            regressions += found
    only_a = [r["id"] for r in a["runs"] if r["id"] not in by_b]
    only_b = [r["id"] for r in b["runs"] if r["id"] not in ids_a]
    if only_a:
        shown = ", ".join(only_a[:10]) + (
            f" and {len(only_a) - 10} more" if len(only_a) > 10 else ""
        )
        regressions.append(
            _regression("runs_missing", f"{len(only_a)} run(s) of A are not in B: {shown}")
        )
    return {
        "matched": len(matched),
        "changed": sum(r["changed"] for r in matched),
        "only_a": only_a,
        "only_b": only_b,
        "matched_runs": matched,
    }, regressions


# ----------------------------------------------------------------------------- Monte Carlo


def _p_value(value: Any) -> float | None:
    number = finite_number(value)
    return None if number is None else min(max(number, 0.0), 1.0)


def distribution_shift(a: np.ndarray, b: np.ndarray) -> dict[str, Any]:
    """How a metric's distribution over B's runs differs from A's: the shift of its mean
    and its 95th percentile (B - A), and two two-sample tests of "the same distribution",
    Kolmogorov-Smirnov (any difference in shape or place) and Mann-Whitney U (a shift of
    place), each with its two-sided p-value. Non-finite values are left out."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    shift: dict[str, Any] = {
        "n_a": int(a.size),
        "n_b": int(b.size),
        "mean_a": None,
        "mean_b": None,
        "mean_shift": None,
        "p95_a": None,
        "p95_b": None,
        "p95_shift": None,
        "ks_statistic": None,
        "ks_p_value": None,
        "mann_whitney_u": None,
        "mann_whitney_p_value": None,
    }
    if a.size:
        shift.update(mean_a=float(a.mean()), p95_a=float(np.percentile(a, 95)))
    if b.size:
        shift.update(mean_b=float(b.mean()), p95_b=float(np.percentile(b, 95)))
    if a.size and b.size:
        shift.update(
            mean_shift=_delta(shift["mean_a"], shift["mean_b"]),
            p95_shift=_delta(shift["p95_a"], shift["p95_b"]),
        )
        ks = stats.ks_2samp(a, b)
        mw = stats.mannwhitneyu(a, b, alternative="two-sided")
        shift.update(
            ks_statistic=finite_number(ks.statistic),
            ks_p_value=_p_value(ks.pvalue),
            mann_whitney_u=finite_number(mw.statistic),
            mann_whitney_p_value=_p_value(mw.pvalue),
        )
    return shift


def matrix_point(run_id: str) -> str:
    """The run's matrix point: its id without the Monte Carlo draw (``afsmc-mc0003`` ->
    ``afsmc``; ``mc0003`` -> ``""``, the campaign's one point)."""
    return _MONTE_CARLO_LABEL.sub("", run_id)


def criterion_values(document: dict[str, Any], cid: str, point: str) -> np.ndarray:
    """A criterion's values over the runs at one matrix point (those with a value)."""
    values = [
        finite_number(c.get("value"))
        for r in document["runs"]
        if matrix_point(r["id"]) == point
        for c in r.get("criteria", [])
        if c["id"] == cid
    ]
    return np.array([v for v in values if v is not None], dtype=float)


def compare_distributions(a: dict[str, Any], b: dict[str, Any]) -> list[dict[str, Any]]:
    """For two Monte Carlo campaigns, each criterion's distribution shift at each matrix
    point both have (runs of different controllers or profiles are not one sample)."""
    if not (a["configuration"].get("monte_carlo") and b["configuration"].get("monte_carlo")):
        return []
    points_b = {matrix_point(r["id"]) for r in b["runs"]}
    points = list(dict.fromkeys(p for r in a["runs"] if (p := matrix_point(r["id"])) in points_b))
    ids_b = {c["id"] for c in b["criteria"]}
    limits = {
        side: {c["id"]: finite_number(c.get("limit")) for c in doc["criteria"]}
        for side, doc in (("a", a), ("b", b))
    }
    shifts = []
    for cid in (c["id"] for c in a["criteria"] if c["id"] in ids_b):
        metric = next(c.get("metric") for c in b["criteria"] if c["id"] == cid)
        unit = next((s.get("unit") for s in b["statistics"] if s.get("id") == cid), "")
        for point in points:
            values_a, values_b = criterion_values(a, cid, point), criterion_values(b, cid, point)
            if values_a.size < 2 or values_b.size < 2:
                continue
            shifts.append(
                {
                    "criterion": cid,
                    "point": point,
                    "metric": metric,
                    "unit": unit,
                    "limit_a": limits["a"][cid],
                    "limit_b": limits["b"][cid],
                    **distribution_shift(values_a, values_b),
                }
            )
    return shifts


# ----------------------------------------------------------------------------- inputs


def input_differences(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """What differs in what the campaigns were run from: the run-defining configuration and
    input files (as :func:`qualify.run.judge.definition` has them: rig parameters,
    controllers, loads, profiles, seed, the rig, profile and table files' SHA-256), the
    campaign file, the criteria, the tool; and how many matched runs were simulated from
    other inputs."""
    campaign_file = {
        side: {
            "path": doc["provenance"].get("campaign_file"),
            "sha256": doc["provenance"].get("campaign_sha256"),
        }
        for side, doc in (("a", a), ("b", b))
    }
    by_b = {r["id"]: r for r in b["runs"]}
    matched = [(r, by_b[r["id"]]) for r in a["runs"] if r["id"] in by_b]
    return {
        "definition": differences(definition(a), definition(b)),
        "campaign_file": differences(campaign_file["a"], campaign_file["b"]),
        "criteria": differences(
            {c["id"]: c for c in a["criteria"]}, {c["id"]: c for c in b["criteria"]}
        ),
        "tool": differences(_tool(a["provenance"]), _tool(b["provenance"])),
        "runs_from_other_inputs": sum(
            ra.get("inputs_sha256") != rb.get("inputs_sha256") for ra, rb in matched
        ),
    }


# ----------------------------------------------------------------------------- the document


def compare_documents(
    a: dict[str, Any],
    b: dict[str, Any],
    margin_tolerance_pct: float = DEFAULT_MARGIN_TOLERANCE_PCT,
    folders: tuple[str, str] = ("", ""),
) -> dict[str, Any]:
    """The comparison document of two results documents (``comparison.json`` without the
    run pages chosen): sides, verdicts, regressions, criteria, runs, distributions,
    inputs."""
    if not (finite_number(margin_tolerance_pct) is not None and margin_tolerance_pct >= 0):
        raise ComparisonError(
            f"--margin-tolerance: {margin_tolerance_pct}, expected a percentage >= 0"
        )
    regressions = []
    if a["verdict"] == PASS and _not_pass(b["verdict"]):
        regressions.append(
            _regression("campaign_verdict", f"campaign: {a['verdict']} -> {b['verdict']}")
        )
    criteria, found = compare_criteria(a, b, margin_tolerance_pct)
    regressions += found
    runs, found = compare_runs(a, b, margin_tolerance_pct)
    regressions += found
    return {
        "format_version": COMPARISON_FORMAT,
        "qualify_version": __version__,
        "date_utc": now_utc(),
        "margin_tolerance_pct": float(margin_tolerance_pct),
        "a": _side(a, folders[0]),
        "b": _side(b, folders[1]),
        "verdict": {"a": a["verdict"], "b": b["verdict"], "changed": a["verdict"] != b["verdict"]},
        "regressed": bool(regressions),
        "regressions": regressions,
        "criteria": criteria,
        "runs": runs,
        "distributions": compare_distributions(a, b),
        "inputs": input_differences(a, b),
    }


def pages_for(comparison: dict[str, Any], limit: int) -> list[str]:
    """The changed runs given a page, at most ``limit``: regressions first, then verdict
    changes, then the largest change of margin relative to the limit."""

    def weight(run: dict[str, Any]) -> tuple:
        moved = [
            abs(c["margin_delta_pct_of_limit"])
            for c in run["criteria"]
            if c["margin_delta_pct_of_limit"] is not None
        ]
        verdict_changed = run["verdict"]["a"] != run["verdict"]["b"]
        return (not run["regression"], not verdict_changed, -max(moved, default=0.0))

    changed = [r for r in comparison["runs"]["matched_runs"] if r["changed"]]
    return [r["id"] for r in sorted(changed, key=weight)[: max(limit, 0)]]


def default_out(a: dict[str, Any], b: dict[str, Any], base: Path) -> Path:
    """``<base>/compare-<A>`` for two folders of one campaign, else
    ``<base>/compare-<A>-vs-<B>`` (campaign names)."""
    name_a, name_b = a["campaign"]["name"], b["campaign"]["name"]
    return base / (f"compare-{name_a}" if name_a == name_b else f"compare-{name_a}-vs-{name_b}")


def compare_folders(
    folder_a: Path,
    folder_b: Path,
    out: Path | None = None,
    margin_tolerance_pct: float = DEFAULT_MARGIN_TOLERANCE_PCT,
    run_pages: int = DEFAULT_RUN_PAGES,
) -> tuple[dict[str, Any], Path]:
    """Compare two campaign folders; write ``comparison.json``, ``index.html`` and a page
    per changed run (at most ``run_pages``) to ``out``; the document and ``out``."""
    if run_pages < 0:
        raise ComparisonError(f"--run-pages: {run_pages}, expected a whole number >= 0")
    a, b = read_pair(folder_a, folder_b)
    out = out if out is not None else default_out(a, b, Path.cwd())
    for folder in (folder_a, folder_b):
        if out.resolve().is_relative_to(folder.resolve()):
            raise ComparisonError(
                f"--out {out}: that is {'' if out.resolve() == folder.resolve() else 'inside '}"
                f"{folder}, a campaign folder being compared, which compare never writes: "
                "choose a folder outside both"
            )
    if out.is_dir() and any((p / "results.json").is_file() for p in out.iterdir()):
        raise ComparisonError(
            f"--out {out}: it holds campaign folders (a reports folder), whose index.html "
            "compare would replace: choose another folder"
        )
    comparison = compare_documents(
        a, b, margin_tolerance_pct, (str(folder_a.resolve()), str(folder_b.resolve()))
    )
    from qualify.sinks.compare_report import render_comparison

    pages = pages_for(comparison, run_pages)
    for run in comparison["runs"]["matched_runs"]:
        if run["id"] in pages:
            run["page"] = f"runs/{run['id']}.html"
    comparison["runs"]["pages"] = len(pages)
    notes = render_comparison(out, comparison, (folder_a, folder_b), (a, b))
    comparison["notes"] = notes
    write_json(out / COMPARISON_FILE, comparison)  # last: its pages exist when it does
    return comparison, out
