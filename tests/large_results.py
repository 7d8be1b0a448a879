"""A campaign's results grown to thousands of runs without simulating them, for the report.

The shipped Monte Carlo campaign (its criteria, dispersions and keep policy) runs two
short runs for real; :func:`grow` then writes a results.json of ``runs`` records shaped as
the executor writes them: dispersed parameters drawn around the real ones, criterion
values drawn so that a few runs fail, some runs in error, margins and verdicts from
:func:`judge_value`, the statistics from :func:`campaign_document` and the kept set from
:func:`kept_runs`. The worst runs of the criteria get a real run's files, so the envelope
charts overlay them as a real campaign's page does.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from qualify.campaign.loader import load_campaign
from qualify.cli import main
from qualify.evaluate.criteria import ERROR, judge_value, not_evaluated, worst_verdict
from qualify.io.files import write_json
from qualify.run.executor import campaign_document
from qualify.run.keep import FULL, SUMMARY, kept_runs

ROOT = Path(__file__).resolve().parent.parent
ERROR_SHARE = 0.003  # of the runs end in error
REAL_RUNS = 2


def real_campaign(folder: Path) -> Path:
    """The shipped Monte Carlo campaign, 1 s long and of two runs, run: its folder."""
    text = (ROOT / "campaigns" / "monte_carlo.yaml").read_text()
    text = text.replace("../rigs/", f"{ROOT / 'rigs'}/").replace("runs: 120", f"runs: {REAL_RUNS}")
    text = text.replace("simulation:\n", "simulation:\n  duration_s: 1.0\n", 1)
    path = folder / "monte_carlo.yaml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(folder / "out"), "--jobs", "2"]) in (0, 1)
    return folder / "out" / "monte-carlo-robustness"


def _record(template: dict[str, Any], index: int, rng: np.random.Generator, criteria) -> dict:
    record = copy.deepcopy(template)
    record["index"], record["id"] = index, f"mc{index:04d}"
    for name, value in record["parameters"].items():
        if name.startswith("rig."):
            record["parameters"][name] = value * (1 + 0.07 * rng.standard_normal())
    if rng.random() < ERROR_SHARE:
        record["error"] = "synthetic: the solver stopped"
        record["criteria"] = not_evaluated(criteria, "the run did not complete")
        record["verdict"] = ERROR
        return record
    for result, k in zip(record["criteria"], criteria, strict=True):
        # log-normal around 0.6 of the limit: about 0.5 % of the runs beyond it, per criterion
        value = k["limit"] * math.exp(math.log(0.6) + 0.2 * rng.standard_normal())
        result["value"] = value
        result["margin"], result["verdict"] = judge_value(k["metric"], k["limit"], value)
    record["verdict"] = worst_verdict([c["verdict"] for c in record["criteria"]])
    return record


def grow(folder: Path, runs: int, seed: int = 22) -> dict[str, Any]:
    """Rewrite the real campaign's results.json in ``folder`` with ``runs`` records (the
    real ones first): the results document written."""
    real = json.loads((folder / "results.json").read_text())
    loaded = load_campaign(Path(real["inputs"][0]["path"]))
    criteria = real["criteria"]
    rng = np.random.default_rng(seed)
    records = real["runs"][:REAL_RUNS]
    records += [
        _record(real["runs"][i % REAL_RUNS], i, rng, criteria) for i in range(REAL_RUNS, runs)
    ]
    keep = loaded.campaign.keep
    kept = kept_runs(keep, loaded.campaign.seed, records, [k["id"] for k in criteria])
    for i, record in enumerate(records[REAL_RUNS:], REAL_RUNS):
        record["detail"] = FULL if i in kept else SUMMARY
        if record["detail"] == SUMMARY:
            record["files"] = {n: f for n, f in record["files"].items() if n == "spec.json"}
    document = campaign_document(loaded, records, real["inputs"], real["provenance"])
    document["kept"] = {
        "policy": keep.model_dump(mode="json"),
        "runs": {records[i]["id"]: why for i, why in kept.items()},
    }
    document["recording"] = real.get("recording")
    by_id = {r["id"]: r for r in records}
    for s in document["statistics"]:  # the worst runs' files, a real run's
        worst = by_id.get(s.get("worst_run") or "")
        if worst is not None and worst["index"] >= REAL_RUNS and worst["detail"] == FULL:
            source = folder / "runs" / real["runs"][worst["index"] % REAL_RUNS]["id"]
            shutil.copytree(source, folder / "runs" / worst["id"], dirs_exist_ok=True)
    write_json(folder / "results.json", document)
    return document
