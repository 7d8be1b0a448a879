"""Campaign-level judgement: per-criterion statistics, yields, the campaign's verdict.

A criterion with ``min_yield_pct`` passes the campaign when enough of its runs
pass: judged on the observed yield k/n, or, with ``yield_confidence`` c, on
the one-sided Clopper-Pearson lower bound of the yield at confidence c (the
smallest yield p for which k or more passes out of n still have a
probability of at least 1 - c). Every criterion's statistics carry that bound
(at 95 % when the criterion names no confidence), so a reviewer sees how
little 40 runs prove. A criterion without ``min_yield_pct`` passes only when
every run passes it. A criterion that could not be evaluated on some run
(a run that did not complete, a window with no samples) is ``error``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.stats import beta

from qualify.evaluate.criteria import ERROR, FAIL, PASS, worst_verdict
from qualify.evaluate.metrics import METRICS

DEFAULT_CONFIDENCE = 0.95  # of the lower yield bound shown when a criterion names none
OBSERVED, LOWER_BOUND = "observed", "lower_bound"


def yield_lower_bound(passed: int, runs: int, confidence: float) -> float:
    """One-sided Clopper-Pearson lower confidence bound of a yield, as a fraction.

    The p that solves P(X >= passed | n = runs, p) = 1 - confidence, i.e. the
    (1 - confidence) quantile of Beta(passed, runs - passed + 1); 0 when
    nothing passed. With every run passing it is (1 - confidence)^(1/runs).
    """
    if not 0 <= passed <= runs or runs == 0:
        raise ValueError(f"need 0 <= passed <= runs and runs > 0, got {passed} of {runs}")
    if passed == 0:
        return 0.0
    return float(beta.ppf(1.0 - confidence, passed, runs - passed + 1))


def criterion_statistics(criterion: dict[str, Any], runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Yield (observed and its lower confidence bound), worst value, spread and verdict of
    one criterion over the runs it judges (those whose records hold it)."""
    cid = criterion["id"]
    runs = [r for r in runs if any(c["id"] == cid for c in r["criteria"])]
    results = [c for r in runs for c in r["criteria"] if c["id"] == cid]
    values = np.array([c["value"] for c in results if c["value"] is not None])
    passed = sum(c["verdict"] == PASS for c in results)
    errored = [
        r["id"] for r in runs for c in r["criteria"] if c["id"] == cid and c["verdict"] == ERROR
    ]
    sense = METRICS[criterion["metric"]].sense
    minimum = criterion.get("min_yield_pct")
    confidence = criterion.get("yield_confidence")
    shown_confidence = confidence if confidence is not None else DEFAULT_CONFIDENCE
    stats: dict[str, Any] = {
        "id": cid,
        "metric": criterion["metric"],
        "unit": METRICS[criterion["metric"]].unit,
        "limit": criterion["limit"],
        "runs": len(runs),
        "passed": passed,
        "errored": len(errored),
        "yield_pct": 100.0 * passed / len(runs) if runs else 0.0,
        "yield_confidence": shown_confidence,
        "yield_lower_bound_pct": 100.0 * yield_lower_bound(passed, len(runs), shown_confidence)
        if runs
        else 0.0,
        "min_yield_pct": minimum,
        "judged_on": None,
    }
    if values.size:
        worst = float(values.max() if sense == "max" else values.min())
        stats.update(
            worst=worst,
            mean=float(values.mean()),
            std=float(values.std(ddof=1)) if values.size > 1 else 0.0,
            p05=float(np.percentile(values, 5)),
            p50=float(np.percentile(values, 50)),
            p95=float(np.percentile(values, 95)),
        )
        stats["worst_run"] = next(
            r["id"] for r in runs for c in r["criteria"] if c["id"] == cid and c["value"] == worst
        )
    if errored:
        stats["verdict"] = ERROR
        stats["errored_runs"] = errored
    elif minimum is not None:
        stats["judged_on"] = LOWER_BOUND if confidence is not None else OBSERVED
        judged = stats["yield_lower_bound_pct"] if confidence is not None else stats["yield_pct"]
        stats["verdict"] = PASS if judged >= minimum else FAIL
    else:
        stats["verdict"] = PASS if runs and passed == len(runs) else FAIL
    return stats


def verdict_reasons(statistics: list[dict[str, Any]], runs: list[dict[str, Any]]) -> list[str]:
    """Why each criterion that does not pass the campaign does not, one line each (what the
    command line prints under the campaign's verdict; a yield in junit.xml's words; for a
    criterion that could not be judged, the first such run's message)."""
    messages = {(r["id"], c["id"]): c.get("message") for r in runs for c in r["criteria"]}
    reasons = []
    for s in statistics:
        if s["verdict"] == PASS:
            continue
        if s["verdict"] == ERROR:
            first = s["errored_runs"][0]
            why = (
                f"could not be judged on {s['errored']} of {s['runs']} runs; "
                f"{first}: {messages.get((first, s['id']))}"
            )
        elif s["judged_on"] is not None:
            why = yield_text(s)
        else:
            why = f"{s['runs'] - s['passed']} of {s['runs']} runs fail it{_worst_text(s)}"
        reasons.append(f"{s['id']}: {why}")
    return reasons


def yield_text(stats: dict[str, Any]) -> str:
    """The yield against its minimum, with the confidence bound when the statistics have one."""
    text = (
        f"yield {stats.get('yield_pct', 0.0):.4g} % ({stats.get('passed', 0)} of "
        f"{stats.get('runs', 0)} runs pass), minimum {stats.get('min_yield_pct'):g} %"
    )
    bound = stats.get("yield_lower_bound_pct")
    if bound is not None:
        confidence = stats.get("yield_confidence")
        text += f", lower bound {bound:.4g} %"
        if confidence is not None:
            text += f" at {confidence * 100:g} % confidence"
    if stats.get("judged_on"):
        judged = "the lower bound" if stats["judged_on"] == "lower_bound" else stats["judged_on"]
        text += f", judged on {judged}"
    return text + _worst_text(stats)


def _worst_text(stats: dict[str, Any]) -> str:
    if stats.get("worst") is None:
        return ""
    return f"; worst {stats['worst']:.6g} {stats['unit']} ({stats.get('worst_run')})"


def campaign_verdict(statistics: list[dict[str, Any]], runs: list[dict[str, Any]]) -> str:
    """error if any run errored; else the worst of the criteria's campaign-level verdicts."""
    if any(r["verdict"] == ERROR for r in runs):
        return ERROR
    return worst_verdict([s["verdict"] for s in statistics])
