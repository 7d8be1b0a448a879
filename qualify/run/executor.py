"""Run a campaign's runs on local worker processes and write its results.

Layout under ``<out>/<campaign>/``: ``runs/<run-id>/{signals.parquet,
controller.parquet, result.json, ...}``, then ``junit.xml`` and every other output registered in
:mod:`qualify.sinks.outputs`, ``results.json`` last. Each run is
independent and seeded from the campaign, so results are the same for any
number of workers. A finished run (its ``result.json``, written last and
atomically) is kept if the campaign is interrupted, and skipped on
``resume`` when its inputs are unchanged.
"""

from __future__ import annotations

import errno
import shutil
import time
from collections.abc import Callable
from concurrent.futures import as_completed
from contextlib import ExitStack
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from qualify.campaign.cost import estimate, free_disk_bytes, quantity
from qualify.campaign.expand import RunSpec, campaign_inputs
from qualify.campaign.loader import CampaignError, LoadedCampaign
from qualify.control import OpenLoop
from qualify.errors import OutputError
from qualify.evaluate.criteria import ERROR, FAIL, PASS, verdicts_hold
from qualify.evaluate.statistics import campaign_verdict, criterion_statistics, verdict_reasons
from qualify.io.files import file_entry, matches_entry, read_json
from qualify.plugins import plugins_sha256
from qualify.processes import worker_pool
from qualify.rig import Rig
from qualify.run.keep import (
    FULL,
    Detail,
    kept_runs,
    planned_details,
    ranked_sample,
    summary_every,
)
from qualify.run.lock import folder_lock
from qualify.run.worker import RESULT_FILE, RUN_FILES, execute_run
from qualify.sim import Scenario, SimOptions, simulate
from qualify.sinks.envelopes import (
    ENVELOPES_FILE,
    STATE_FILE,
    EnvelopeAccumulator,
    bin_size,
    enveloped,
    write_envelopes,
)
from qualify.sinks.layout import RECORDING_FILE, layout_file
from qualify.sinks.outputs import write_outputs
from qualify.sinks.parquet import SIGNALS_FILE, is_current
from qualify.sinks.recording import (
    RecordingOptions,
    application_id,
    logging_disabled_by_environment,
    release_finished_recordings,
    write_blueprint,
    write_envelope_recording,
)
from qualify.sinks.report import render_campaign_page, render_run_pages
from qualify.sinks.results import RESULTS_FORMAT, code_sha256, provenance

MARKER = ".qualify-campaign"
# the envelopes' state is saved at most this often while runs finish (what a killed campaign
# keeps; 23 MB with a 500-run sample: saved every 5 s, it cost about 2.5 s of CPU at 10,000 runs)
STATE_EVERY_S = 30.0


@dataclass(frozen=True)
class CampaignOutcome:
    """What a campaign run produced."""

    name: str
    folder: Path
    verdict: str
    counts: dict[str, int]
    skipped: int
    recording_error: str | None = None  # the campaign's .rrd could not be written
    envelopes_missing: int = 0  # runs whose envelope bins could not be made (resume retries)
    reasons: tuple[str, ...] = ()  # why each criterion that does not pass does not


def _prepare_folder(folder: Path, resume: bool) -> None:
    if folder.exists() and not (folder / MARKER).exists():
        raise CampaignError(
            f"{folder}: exists and is not a qualify campaign output; not touching it"
        )
    try:
        if folder.exists() and not resume:
            shutil.rmtree(folder)
        (folder / "runs").mkdir(parents=True, exist_ok=True)
        (folder / MARKER).touch()
    except OSError as exc:
        where = exc.filename or folder
        raise OutputError(
            f"{where}: cannot write the campaign's outputs ({exc.strerror})"
        ) from None


def _remove_temporary_files(folder: Path) -> None:
    """The temporary files of writes that failed (atomic writes leave none; a killed
    process may)."""
    for tmp in folder.rglob(".*.tmp"):
        tmp.unlink(missing_ok=True)


def _write_failure(loaded: LoadedCampaign, folder: Path, exc: OSError) -> str:
    where = exc.filename or folder
    if exc.errno == errno.ENOSPC:
        needs = quantity(estimate(loaded).disk_bytes, "B")
        free = quantity(free_disk_bytes(folder), "B")
        return (
            f"{where}: no space left on the device (the campaign needs about {needs}, {free} "
            "free); the finished runs are kept: free space and run again with --resume"
        )
    return f"{where}: cannot write the campaign's outputs ({exc.strerror})"


def _finished(
    folder: Path, spec: RunSpec, recording: RecordingOptions, code: str, plugins: str
) -> dict[str, Any] | None:
    """The record of a run that need not run again: same inputs, simulated by the same
    ``code`` (:func:`~qualify.sinks.results.code_sha256`) with the same ``plugins``
    (:func:`~qualify.plugins.plugins_sha256`), every file it lists intact (and its
    recording, when it kept its detail)."""
    run_dir = folder / "runs" / spec.id
    try:
        record = read_json(run_dir / RESULT_FILE)
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("id") != spec.id or record.get("error"):
        return None  # a run that did not complete runs again (a full disk, a lost worker)
    full = record.get("detail", FULL) == FULL
    if full and recording.enabled and not (run_dir / RECORDING_FILE).is_file():
        return None
    if not verdicts_hold(record, spec.data["criteria"]):  # recomputed, not trusted
        return None
    if (record.get("inputs_sha256"), record.get("criteria_sha256")) != (
        spec.inputs_sha256,
        spec.criteria_sha256,
    ):
        return None
    if record.get("code_sha256") != code:  # other numbers: a campaign is of one code
        return None
    if record.get("plugins_sha256", "") != plugins:  # and of one set of plug-ins
        return None
    files = record.get("files")
    if not isinstance(files, dict) or not set(files) <= set(RUN_FILES):
        return None
    if not all(matches_entry(run_dir / name, entry) for name, entry in files.items()):
        return None
    if SIGNALS_FILE in files and not is_current(run_dir / SIGNALS_FILE):
        return None  # stored by an older qualify: its columns would not match the others'
    return record


def warm_up() -> None:
    """Load the compiled loops in this process, recording every signal and recording the
    tracking signals alone (forked workers then share them)."""
    scenario = Scenario(duration_s=0.001, actuator="locked")
    for signals in ("all", "tracking"):
        simulate(Rig(), OpenLoop(), scenario, SimOptions(signals=signals))


def configuration_of(loaded: LoadedCampaign) -> dict[str, Any]:
    """The campaign's run-defining configuration, as results.json and the report show it."""
    c = loaded.campaign
    return {
        "simulation": {
            "actuator": c.actuator,
            **c.simulation.model_dump(mode="json"),
            "substeps": c.simulation.substeps or "automatic (h x fastest mode <= 1)",
        },
        "rig": loaded.rig.model_dump(mode="json"),
        "rig_source": {
            "from": str(c.rig.from_file) if c.rig.from_file else None,
            "set": dict(c.rig.set),
        },
        "controllers": {n: m.model_dump(mode="json") for n, m in c.controllers.items()},
        "loads": {n: m.model_dump(mode="json") for n, m in c.loads.items()} or None,
        "profiles": {n: m.model_dump(mode="json") for n, m in c.profiles.items()} or None,
        "torque_reference": c.torque_reference.model_dump(mode="json")
        if c.torque_reference
        else None,
        "matrix": c.matrix or None,
        "monte_carlo": c.monte_carlo.model_dump(mode="json") if c.monte_carlo else None,
        "logging": c.logging.model_dump(mode="json"),
    }


def _with_baselines(provenance_of: dict[str, Any], loaded: LoadedCampaign) -> dict[str, Any]:
    """The provenance with the baselines the criteria judge against (folder: manifest's
    name, campaign, verdict, date and results.json SHA-256), when there are any."""
    kept = {k: v for k, v in provenance_of.items() if k != "baselines"}
    if loaded.baselines:
        kept["baselines"] = {str(f): b.provenance() for f, b in loaded.baselines.items()}
    return kept


def campaign_document(
    loaded: LoadedCampaign,
    runs: list[dict[str, Any]],
    inputs: list[dict[str, Any]],
    provenance_of: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The content of results.json for these run records, made from ``inputs`` (see
    :func:`campaign_inputs`); ``provenance_of`` None starts a new provenance."""
    c = loaded.campaign
    criteria = [
        {**k.model_dump(mode="json"), "limit": k.limit_value, "limit_text": str(k.limit)}
        for k in c.criteria
    ]
    statistics = [criterion_statistics(k, runs) for k in criteria]
    verdict = campaign_verdict(statistics, runs)
    counts = {v: sum(r["verdict"] == v for r in runs) for v in (PASS, FAIL, ERROR)}
    return {
        "format_version": RESULTS_FORMAT,
        "campaign": {
            "name": c.campaign.name,
            "description": c.campaign.description,
            "unit_under_test": c.campaign.unit_under_test,
        },
        "verdict": verdict,
        "counts": counts,
        "provenance": _with_baselines(
            provenance_of or provenance(loaded.path.resolve(), loaded.sha256, c.seed), loaded
        ),
        "inputs": inputs,
        "configuration": configuration_of(loaded),
        "criteria": criteria,
        "statistics": statistics,
        "runs": runs,
    }


def _run_all(
    work: list[tuple[dict[str, Any], str]],
    campaign: str,
    recording: RecordingOptions,
    collect: Callable[[dict[str, Any]], None],
    jobs: int,
    executor: str,
    client: Any,
) -> None:
    """Execute every (spec, run folder) and ``collect`` each record as it finishes."""
    if executor == "dask" and work:
        from qualify.run.dask_executor import run_on_dask

        run_on_dask(client, work, campaign, recording, collect)
    elif jobs <= 1 or len(work) <= 1:
        for spec, run_dir in work:
            collect(execute_run(spec, run_dir, campaign, recording))
    else:
        warm_up()
        release_finished_recordings()  # workers must not inherit streams of this process
        with worker_pool(jobs) as pool:  # forked: workers inherit the compiled kernel
            futures = [
                pool.submit(execute_run, spec, run_dir, campaign, recording)
                for spec, run_dir in work
            ]
            for future in as_completed(futures):
                collect(future.result())


def run_campaign(
    loaded: LoadedCampaign,
    specs: list[RunSpec],
    out: Path,
    jobs: int = 1,
    resume: bool = False,
    progress: bool = True,
    rerun: bool = True,
    executor: str = "local",
    scheduler: str | None = None,
    client: Any = None,
) -> CampaignOutcome:
    """Execute (or resume) every run, then write the campaign's outputs (results.json,
    junit.xml and those registered, :mod:`qualify.sinks.outputs`) and the recording.

    ``rerun`` False (or the campaign's ``logging.rerun: false``, or RERUN=off)
    writes no Rerun recordings. ``executor`` "dask" runs the runs as tasks on
    the Dask scheduler at ``scheduler`` (or an existing ``client``, or a
    LocalCluster of ``jobs`` processes); see :mod:`qualify.run.dask_executor`.
    """
    name = loaded.campaign.campaign.name
    folder = out / name
    logging = loaded.campaign.logging
    enabled = rerun and logging.rerun and not logging_disabled_by_environment()
    recording = RecordingOptions(enabled=enabled, rate_Hz=logging.rate_Hz)
    with ExitStack() as stack:
        if executor == "dask" and client is None:  # connect before touching the output folder
            from qualify.run.dask_executor import dask_client

            client = stack.enter_context(dask_client(scheduler, jobs))
        stack.enter_context(folder_lock(folder, "run"))
        try:
            return _execute(
                loaded,
                specs,
                folder,
                jobs,
                resume,
                progress,
                recording,
                executor,
                client,
            )
        except OSError as exc:  # a full disk or a folder that went away mid-campaign
            _remove_temporary_files(folder)
            raise OutputError(_write_failure(loaded, folder, exc)) from None


def _execute(
    loaded: LoadedCampaign,
    specs: list[RunSpec],
    folder: Path,
    jobs: int,
    resume: bool,
    progress: bool,
    recording: RecordingOptions,
    executor: str,
    client: Any,
) -> CampaignOutcome:
    name = loaded.campaign.campaign.name
    keep = loaded.campaign.keep
    _prepare_folder(folder, resume)
    rate = loaded.campaign.simulation.control_rate_Hz
    ids = [s.id for s in specs]  # in index order
    measured = [s.index for s in specs if s.data.get("measured")]  # judged on rig logs
    plan = planned_details(keep, loaded.campaign.seed, ids, rate, measured)
    code = code_sha256()  # before the workers start: forked ones inherit it
    plugins = plugins_sha256()
    envelopes = None
    if keep.envelopes:
        sample = ranked_sample(loaded.campaign.seed, ids, keep.envelope_sample_runs, "envelopes")
        every = bin_size(rate, keep.envelope_rate_Hz)
        envelopes = EnvelopeAccumulator(sample, every / rate, code + plugins)
        if resume:
            envelopes.load_state(folder / STATE_FILE, {s.index: s.inputs_sha256 for s in specs})
    records: dict[int, dict[str, Any]] = {}
    pending, missing = [], []  # missing: finished runs the saved envelopes do not hold
    for spec in specs:
        done = _finished(folder, spec, recording, code, plugins) if resume else None
        if done is None:
            if resume:  # what a damaged run or other code left must not be listed as its
                shutil.rmtree(folder / "runs" / spec.id, ignore_errors=True)
            pending.append(spec)
            continue
        records[spec.index] = done
        if envelopes is not None and spec.index not in envelopes.included and enveloped(spec.data):
            missing.append(spec)
    skipped = len(records)
    bar = tqdm(
        total=len(specs), initial=skipped, unit="run", desc=name, disable=not progress, leave=False
    )
    failures = sum(r["verdict"] != PASS for r in records.values())
    saved = time.monotonic()

    def collect(record: dict[str, Any]) -> None:
        nonlocal failures, saved
        bins = record.pop("_envelope", None)
        if envelopes is not None:
            if bins is not None:
                envelopes.add(record["index"], record["inputs_sha256"], bins)
            elif not record.get("envelope_only"):  # no signals: it errored, or is a rig log
                envelopes.included[record["index"]] = record["inputs_sha256"]
            # an envelope-only task without bins (it could not simulate the run again) leaves
            # the run out: results.json names it, and the next resume tries again
            if time.monotonic() - saved > STATE_EVERY_S:  # what a killed campaign keeps
                envelopes.save_state(folder / STATE_FILE)
                saved = time.monotonic()
        if record.pop("envelope_only", False):
            return
        fresh = record["index"] not in records
        records[record["index"]] = record
        if fresh:
            failures += record["verdict"] != PASS
            bar.set_postfix(failures=failures, refresh=False)
            bar.update()

    def work_of(
        chosen: list[RunSpec], details: dict[int, Detail], only: bool = False
    ) -> list[tuple[dict, str]]:
        every = bin_size(rate, keep.envelope_rate_Hz) if envelopes is not None else None
        return [
            (
                {
                    **vars(s),  # the fields as they are: asdict's deep copy cost 1-2 ms a run
                    "detail": asdict(details[s.index]),
                    "envelope_every": every,
                    "envelope_only": only,
                    "plugins_sha256": plugins,
                },
                str(folder / "runs" / s.id),
            )
            for s in chosen
        ]

    if recording.enabled:  # before the runs: their pages link it
        write_blueprint(layout_file(folder, name), application_id(name))
    work = work_of(pending, plan) + work_of(missing, plan, only=True)
    try:
        _run_all(work, name, recording, collect, jobs, executor, client)
        # the kept set, from the results alone: runs whose stored detail differs run again
        # (deterministic, so with the same numbers) with the detail they must keep
        runs = [records[i] for i in sorted(records)]
        kept = kept_runs(keep, loaded.campaign.seed, runs, [k.id for k in loaded.campaign.criteria])
        every = summary_every(keep, rate)
        redo = {
            r["index"]: Detail(r["index"] in kept, False, every)
            for r in runs
            if (r.get("detail", FULL) == FULL) != (r["index"] in kept)
        }
        for index in redo:
            shutil.rmtree(folder / "runs" / records[index]["id"], ignore_errors=True)
        work = work_of([s for s in specs if s.index in redo], redo)
        _run_all(work, name, recording, collect, jobs, executor, client)
    except BaseException:  # interrupted: finished runs stay, partial ones go
        for spec, run_dir in work:
            if not spec["envelope_only"] and not (Path(run_dir) / RESULT_FILE).is_file():
                shutil.rmtree(run_dir, ignore_errors=True)
        if envelopes is not None:
            envelopes.save_state(folder / STATE_FILE)
        raise
    bar.close()
    runs = [records[i] for i in sorted(records)]
    document = campaign_document(loaded, runs, campaign_inputs(loaded, specs))
    document["kept"] = {
        "policy": keep.model_dump(mode="json"),
        "runs": {runs[i]["id"]: why for i, why in kept.items()},
    }
    table = envelopes.table() if envelopes is not None else None  # once: its quantiles
    if envelopes is not None:
        write_envelopes(folder / ENVELOPES_FILE, table)
        envelopes.save_state(folder / STATE_FILE)
        left_out = [s.id for s in specs if s.index not in envelopes.included and enveloped(s.data)]
        if left_out:
            document["envelopes_missing"] = left_out
    if recording.enabled:
        try:
            target = folder / f"{name}.rrd"
            write_envelope_recording(target, application_id(name), table)
            document["recording"] = {"file": target.name, **file_entry(target)}
        except (RuntimeError, OSError) as exc:  # the runs, results and report stand without it
            document["recording_error"] = str(exc)
    write_outputs(folder, document)
    render_run_pages(folder, jobs=jobs, missing_only=True)  # the workers rendered theirs
    render_campaign_page(folder)
    return CampaignOutcome(
        name,
        folder,
        document["verdict"],
        document["counts"],
        skipped,
        document.get("recording_error"),
        len(document.get("envelopes_missing", [])),
        tuple(verdict_reasons(document["statistics"], document["runs"])),
    )
