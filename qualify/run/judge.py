"""Re-evaluate a campaign's stored runs against its (possibly edited) criteria, without simulating.

Metrics are recomputed from the stored ``signals.parquet`` (exact when the
signals were stored at the control rate, the default) and, for the surplus
suppression ratio, the stored uncompensated ``baseline.parquet``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from qualify.campaign.expand import expand
from qualify.campaign.loader import CampaignError, load_campaign
from qualify.evaluate.criteria import worst_verdict
from qualify.run.executor import campaign_document
from qualify.run.worker import BASELINE_FILE, RESULT_FILE, SIGNALS_FILE, build, judge
from qualify.sinks.files import read_json
from qualify.sinks.junit import write_junit
from qualify.sinks.report import render_campaign_report
from qualify.sinks.results import write_results


def judge_folder(folder: Path, campaign_file: Path | None = None) -> tuple[list[str], str]:
    """Re-judge every run in ``folder``; returns (lines describing changed verdicts, verdict)."""
    results_path = folder / "results.json"
    if not results_path.is_file():
        raise CampaignError(f"{folder}: no results.json here; expected <out>/<campaign>")
    previous = read_json(results_path)
    path = campaign_file or Path(previous["provenance"]["campaign_file"])
    loaded = load_campaign(path)
    old_runs = {r["id"]: r for r in previous["runs"]}
    changed: list[str] = []
    runs: list[dict[str, Any]] = []
    for spec in expand(loaded):
        run_dir = folder / "runs" / spec.id
        old = old_runs.get(spec.id)
        if old is None or not (run_dir / RESULT_FILE).is_file():
            raise CampaignError(f"{folder}: run {spec.id} is not stored; run the campaign again")
        if old["verdict"] == "error" and not old.get("criteria"):
            runs.append(old)
            continue
        signals = pd.read_parquet(run_dir / SIGNALS_FILE)
        baseline_path = run_dir / BASELINE_FILE
        baseline = pd.read_parquet(baseline_path) if baseline_path.is_file() else None
        context = build(spec.data)[4]
        criteria = judge(spec.data, signals, baseline, context)
        record = {
            **old,
            "criteria": criteria,
            "verdict": worst_verdict([c["verdict"] for c in criteria]),
        }
        before = {c["id"]: c["verdict"] for c in old.get("criteria", [])}
        for c in criteria:
            if before.get(c["id"]) != c["verdict"]:
                changed.append(
                    f"{spec.id} {c['id']}: {before.get(c['id'], 'new')} -> {c['verdict']}"
                )
        runs.append(record)
    document = campaign_document(loaded, runs)
    if previous.get("recording"):  # the campaign's recording is not re-made
        document["recording"] = previous["recording"]
    write_junit(folder / "junit.xml", loaded.campaign.campaign.name, runs)
    write_results(results_path, document)
    render_campaign_report(folder)
    return changed, document["verdict"]
