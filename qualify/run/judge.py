"""Re-judge a campaign's stored runs under its (possibly edited) criteria.

``judge`` gives the verdict ``qualify run`` would give: each criterion is
evaluated on the same signals at the same rate as when the campaign ran.
Signals stored at the control rate (and unchanged since, by their SHA-256)
are read back; a run stored at a lower rate is simulated again, which is
deterministic and so bit-identical, never judged on the decimated copy. A run
to simulate again that other code simulated (its ``code_sha256``) is refused:
its numbers would change.

It re-judges, never re-describes: when anything but the criteria changed
since the runs were simulated (rig, actuator, profiles and their files'
contents, loads, controllers, simulation, matrix, dispersions, seed,
logging), it refuses and names each changed key. Afterwards every artefact
agrees: results.json (with the judgement appended to its provenance),
junit.xml and every other output registered in :mod:`qualify.sinks.outputs`, each
run's result.json and page, and the campaign page. The
Rerun recordings are not re-made: they show the limits as simulated, and
the report says so.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from qualify import __version__
from qualify.campaign.expand import RunSpec, campaign_inputs, expand
from qualify.campaign.loader import CampaignError, LoadedCampaign, load_campaign
from qualify.control import OpenLoop
from qualify.errors import OutputError
from qualify.evaluate.criteria import frequency_response, worst_verdict
from qualify.evaluate.statistics import verdict_reasons
from qualify.io.files import verified_run_file, write_json
from qualify.plugins import loaded_plugins, plugins_sha256
from qualify.processes import hold_freed_memory, map_in_workers
from qualify.run.executor import campaign_document, configuration_of, warm_up
from qualify.run.keep import FULL, kept_runs
from qualify.run.lock import folder_lock
from qualify.run.worker import (
    BASELINE_FILE,
    RESULT_FILE,
    SIGNALS_FILE,
    build,
    error_record,
    judge_tracked,
    read_tracking_only,
    tracking,
)
from qualify.sim import simulate
from qualify.sinks.outputs import write_outputs
from qualify.sinks.report import render_campaign_report
from qualify.sinks.results import code_sha256, now_utc, read_results

MAX_LISTED_CHANGES = 200  # verdict changes kept in a judgement's provenance entry


@dataclass(frozen=True)
class Judgement:
    """What ``judge`` did: verdict changes (one line each), the new verdict, how many runs
    were simulated again (their signals stored below the control rate, or not kept), how
    many of those kept no signals (the keep policy), and which runs the keep policy now
    keeps without their detail being stored (``qualify run --resume`` stores it)."""

    changed: list[str]
    verdict: str
    verdict_before: str
    resimulated: int
    unkept: int = 0
    detail_missing: tuple[str, ...] = ()
    reasons: tuple[str, ...] = ()  # why each criterion that does not pass does not


def definition(document: dict[str, Any]) -> dict[str, Any]:
    """What defines a campaign's simulations in a results document: everything but the
    criteria and the baselines they judge against (and the execution settings, which never
    change the numbers)."""
    return {
        "campaign": {k: document["campaign"][k] for k in ("name", "unit_under_test")},
        "configuration": document["configuration"],
        "seed": document["provenance"]["seed"],
        "input files": {  # the campaign file itself changes with its criteria
            f["path"]: f["sha256"]
            for f in document["inputs"]
            if f["role"] not in ("campaign", "baseline")
        },
    }


def _normal(tree: Any) -> Any:
    return json.loads(json.dumps(tree))


def differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    """``key.path: old -> new`` for every leaf that differs between two JSON trees."""
    if isinstance(old, dict) and isinstance(new, dict):
        lines = []
        for key in sorted(set(old) | set(new)):
            path = f"{prefix}.{key}" if prefix else str(key)
            if key not in old:
                lines.append(f"{path}: added ({_text(new[key])})")
            elif key not in new:
                lines.append(f"{path}: removed (was {_text(old[key])})")
            else:
                lines.extend(differences(old[key], new[key], path))
        return lines
    if old == new:
        return []
    return [f"{prefix}: {_text(old)} -> {_text(new)}"]


def _text(value: Any) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."


def _check_same_simulations(
    folder: Path, previous: dict[str, Any], fresh: dict[str, Any], specs: list[RunSpec]
) -> None:
    """Refuse (exit 2) when the runs would not be the ones stored."""
    changed = differences(_normal(definition(previous)), _normal(definition(fresh)))
    stored = {r["id"]: r for r in previous["runs"]}
    ids = [s.id for s in specs]
    if not changed:  # what the campaign-level view misses, run by run
        missing = [i for i in ids if i not in stored]
        extra = [i for i in stored if i not in set(ids)]
        if missing or extra:
            changed.append(f"runs: {len(missing)} not stored, {len(extra)} no longer in the matrix")
        changed += [
            f"runs.{s.id}: simulated from other inputs"
            for s in specs
            if s.id in stored and stored[s.id].get("inputs_sha256") != s.inputs_sha256
        ]
    if changed:
        listed = "\n  ".join(changed[:40]) + (
            f"\n  ... and {len(changed) - 40} more" if len(changed) > 40 else ""
        )
        raise CampaignError(
            f"{folder}: judge re-judges stored runs under new criteria, but what defines the "
            f"runs changed since they were simulated:\n  {listed}\n"
            "re-run with qualify run --resume (unchanged runs are kept)"
        )


def _check_same_code(folder: Path, specs: list[RunSpec], stored: dict[str, dict]) -> None:
    """Refuse (exit 2) when a run judge would simulate again was simulated by other code:
    its numbers would change, not only its verdicts. A run judged on its stored signals
    may come from other code (the judgement records the code that judged it)."""
    code = code_sha256()
    again = []
    for spec in specs:
        old = stored[spec.id]
        if old.get("error") or old.get("code_sha256") == code:
            continue
        if _stored_files(asdict(spec), folder / "runs" / spec.id, old) is None:
            again.append(spec.id)
    if again:
        listed = ", ".join(again[:5]) + (f" and {len(again) - 5} more" if len(again) > 5 else "")
        raise CampaignError(
            f"{folder}: {len(again)} runs ({listed}) were simulated by other qualify code "
            f"than this one (code_sha256 {code[:12]}) and judge would simulate them again "
            "(their signals are not stored at the control rate): their numbers would change, "
            "not only their verdicts; run the campaign again with qualify run --resume, "
            "which simulates them under this code"
        )


def _full_rate(spec: dict[str, Any]) -> bool:
    simulation = spec["data"]["simulation"]
    storage = simulation.get("storage_rate_Hz")
    return storage is None or storage == simulation["control_rate_Hz"]


def _needs_baseline(spec: dict[str, Any]) -> bool:
    return any(c["metric"] == "surplus_suppression_pct" for c in spec["data"]["criteria"])


def _stored_files(spec: dict[str, Any], directory: Path, old: dict[str, Any]) -> list[Path] | None:
    """The stored files a run is judged on (its signals, then its baseline if its criteria
    need one), verified; None when it must be simulated again (its signals decimated or not
    kept, ``detail: summary`` in :mod:`qualify.run.keep`, or a needed baseline missing)."""
    signals = verified_run_file(directory, old, SIGNALS_FILE)  # a damaged file: refused
    baseline = verified_run_file(directory, old, BASELINE_FILE)
    files = [signals, baseline] if _needs_baseline(spec) else [signals]
    if old.get("detail", FULL) != FULL or not _full_rate(spec) or None in files:
        return None
    return files


def rejudge_run(spec: dict[str, Any], run_dir: str, old: dict[str, Any]) -> tuple[dict, bool]:
    """The run's record under its specification's criteria, and whether it was simulated
    again (:func:`_stored_files`)."""
    hold_freed_memory()
    directory, data = Path(run_dir), spec["data"]
    judged = {"criteria_sha256": spec["criteria_sha256"]}
    if old.get("error"):  # the run did not complete: its criteria stay unevaluated
        record = {**old, **error_record(spec, old["error"]), **judged}
        return {**record, "code_sha256": old.get("code_sha256")}, False
    stored = _stored_files(spec, directory, old)
    needs_baseline = _needs_baseline(spec)
    every_signal = None
    if stored is not None:
        signals = pd.read_parquet(stored[0])
        baseline = pd.read_parquet(stored[1]) if needs_baseline else None
        context = build(data)[4]
    else:
        rig, controller, scenario, options, context = build(data)
        lean = read_tracking_only(data["criteria"])
        recorded = tracking(options) if lean else options
        signals = simulate(rig, controller, scenario, recorded).signals
        if lean:  # where a plug-in metric reads a column it does not declare

            def every_signal() -> pd.DataFrame:
                return simulate(rig, controller, scenario, options).signals

        if needs_baseline:  # its criterion reads the tracking signals alone
            baseline = simulate(rig, OpenLoop(), scenario, tracking(options)).signals
        else:
            baseline = None
    criteria, signals = judge_tracked(data, signals, baseline, context, every_signal)
    verdict = worst_verdict([c["verdict"] for c in criteria])
    response = frequency_response(data["criteria"], signals, context)
    record = {**old, "criteria": criteria, "verdict": verdict, "frequency_response": response}
    return {**record, **judged}, stored is None


def judge_folder(folder: Path, campaign_file: Path | None = None, jobs: int = 1) -> Judgement:
    """Re-judge every run in ``folder`` under the campaign file's criteria (the one the
    runs were simulated from unless ``campaign_file`` names another)."""
    with folder_lock(folder, "judge"):
        return _judge_locked(folder, campaign_file, jobs)


def _judge_locked(folder: Path, campaign_file: Path | None, jobs: int) -> Judgement:
    previous = read_results(folder / "results.json")
    path = campaign_file or Path(previous["provenance"]["campaign_file"])
    loaded: LoadedCampaign = load_campaign(path)
    if loaded.campaign.campaign.name != previous["campaign"]["name"]:
        raise CampaignError(
            f"{path}: campaign {loaded.campaign.campaign.name!r}, but {folder} holds "
            f"campaign {previous['campaign']['name']!r}"
        )
    specs = expand(loaded)
    inputs = campaign_inputs(loaded, specs)
    fresh = {
        "campaign": {
            "name": loaded.campaign.campaign.name,
            "unit_under_test": loaded.campaign.campaign.unit_under_test,
        },
        "configuration": configuration_of(loaded),
        "provenance": {"seed": loaded.campaign.seed},
        "inputs": inputs,
    }
    _check_same_simulations(folder, previous, fresh, specs)
    stored = {r["id"]: r for r in previous["runs"]}
    for spec in specs:
        if not (folder / "runs" / spec.id / RESULT_FILE).is_file():
            raise OutputError(
                f"{folder}: run {spec.id} has no {RESULT_FILE}; run the campaign again "
                "with qualify run --resume"
            )
    _check_same_code(folder, specs, stored)
    work = [(asdict(s), str(folder / "runs" / s.id), stored[s.id]) for s in specs]
    outcomes = map_in_workers(rejudge_run, work, jobs, before_fork=warm_up)
    runs = [record for record, _ in outcomes]
    changed = []
    for record in runs:
        before = {c["id"]: c["verdict"] for c in stored[record["id"]].get("criteria", [])}
        changed += [
            f"{record['id']} {c['id']}: {before.get(c['id'], 'new')} -> {c['verdict']}"
            for c in record["criteria"]
            if before.get(c["id"]) != c["verdict"]
        ]
    date = now_utc()
    plugins = plugins_sha256()
    for record in runs:
        record["judged_utc"] = date
        record["plugins_sha256"] = plugins  # its values are now of the judging plug-ins
        write_json(folder / "runs" / record["id"] / RESULT_FILE, record, durable=False)
    provenance = dict(previous["provenance"])
    provenance.update(
        campaign_file=str(loaded.path.resolve()),
        campaign_sha256=loaded.sha256,
        qualify_version=__version__,
        code_sha256=code_sha256(),
        plugins=loaded_plugins(),
        date_utc=date,
    )
    document = campaign_document(loaded, runs, inputs, provenance)
    document["provenance"]["judgements"] = [
        *previous["provenance"]["judgements"],
        {
            "date_utc": provenance["date_utc"],
            "campaign_sha256": loaded.sha256,
            "qualify_version": __version__,
            "code_sha256": code_sha256(),
            "plugins": loaded_plugins(),
            "verdict_before": previous["verdict"],
            "verdict_after": document["verdict"],
            "verdict_changes": len(changed),
            "changes": changed[:MAX_LISTED_CHANGES],
            "resimulated_runs": sum(again for _, again in outcomes),
        },
    ]
    kept = kept_runs(
        loaded.campaign.keep, loaded.campaign.seed, runs, [k.id for k in loaded.campaign.criteria]
    )
    document["kept"] = {
        "policy": loaded.campaign.keep.model_dump(mode="json"),
        "runs": {runs[i]["id"]: why for i, why in kept.items()},
    }
    missing = tuple(runs[i]["id"] for i in kept if runs[i].get("detail", FULL) != FULL)
    unkept = sum(r.get("detail", FULL) != FULL for r in runs)  # an errored run keeps it
    # the campaign's recording and envelopes are not re-made
    for key in ("recording", "recording_error", "envelopes_missing"):
        if key in previous:
            document[key] = previous[key]
    write_outputs(folder, document)
    render_campaign_report(folder, jobs)
    return Judgement(
        changed,
        document["verdict"],
        previous["verdict"],
        sum(again for _, again in outcomes),
        unkept,
        missing,
        tuple(verdict_reasons(document["statistics"], document["runs"])),
    )
