"""Campaign-level judgement: per-criterion statistics, yields, the campaign's verdict."""

from __future__ import annotations

from typing import Any

import numpy as np

from qualify.evaluate.criteria import ERROR, FAIL, METRICS, PASS, worst_verdict


def criterion_statistics(criterion: dict[str, Any], runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Yield, worst value and spread of one criterion over the runs."""
    cid = criterion["id"]
    results = [c for r in runs for c in r.get("criteria", []) if c["id"] == cid]
    values = np.array([c["value"] for c in results if c["value"] is not None], dtype=float)
    passed = sum(c["verdict"] == PASS for c in results)
    sense = METRICS[criterion["metric"]].sense
    stats: dict[str, Any] = {
        "id": cid,
        "metric": criterion["metric"],
        "unit": METRICS[criterion["metric"]].unit,
        "limit": criterion["limit"],
        "runs": len(runs),
        "passed": passed,
        "yield_pct": 100.0 * passed / len(runs) if runs else 0.0,
        "min_yield_pct": criterion.get("min_yield_pct"),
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
        worst_run = next(
            r["id"]
            for r in runs
            for c in r.get("criteria", [])
            if c["id"] == cid and c["value"] == worst
        )
        stats["worst_run"] = worst_run
    if criterion.get("min_yield_pct") is not None:
        stats["verdict"] = PASS if stats["yield_pct"] >= criterion["min_yield_pct"] else FAIL
    else:
        stats["verdict"] = PASS if passed == len(runs) else FAIL
    return stats


def campaign_verdict(statistics: list[dict[str, Any]], runs: list[dict[str, Any]]) -> str:
    """error if any run errored; else fail if any criterion fails at campaign level; else pass."""
    if any(r["verdict"] == ERROR for r in runs):
        return ERROR
    return worst_verdict([s["verdict"] for s in statistics])
