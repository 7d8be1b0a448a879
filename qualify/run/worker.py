"""Execute one run specification: simulate, evaluate the criteria, store the signals.

Runs in a worker process with nothing but its specification. The run's files
(``signals.parquet``, its recording, its report page, then ``result.json``
last) are written atomically, so a run directory with a ``result.json`` is
complete. They are not flushed to the disk one by one (a wait that left the
cores idle a tenth of the time): after an operating-system crash, resume
checks them against the sizes and hashes in ``result.json`` instead.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from qualify.baselines import drawable_bands, run_band
from qualify.campaign.schema import ADAPTERS, SineTorqueReference
from qualify.control import OpenLoop
from qualify.errors import QualifyError
from qualify.evaluate.criteria import (
    ERROR,
    evaluate,
    frequency_response,
    not_evaluated,
    window,
    worst_verdict,
)
from qualify.evaluate.metrics import METRICS, RunContext, surplus_peak_Nm
from qualify.io.files import file_entry, write_json
from qualify.loads.flight import flight_series, flight_sources
from qualify.measured.report import MODEL_FILE, MODEL_OVERLAYS
from qualify.measured.run import judge_measured, read_measured
from qualify.processes import hold_freed_memory
from qualify.profiles import RecordedProfile
from qualify.rig import Rig
from qualify.rig.analysis import (
    amplifier_response,
    locked_torque_per_volt,
    torque_readout_response,
    zero_order_hold,
)
from qualify.run.keep import FULL, SUMMARY, Detail
from qualify.sim import Scenario, SimOptions, simulate
from qualify.sim.signals import TRACKING_SIGNALS
from qualify.sim.simulate import sine_torque_reference
from qualify.sinks.envelopes import contribution, enveloped
from qualify.sinks.layout import RECORDING_FILE
from qualify.sinks.parquet import (
    BASELINE_FILE,
    CONTROLLER_FILE,
    PROFILE_FILE,
    SIGNALS_FILE,
    file_metadata,
    write_parquet,
    write_profile_channels,
    write_run_signals,
)
from qualify.sinks.recording import RecordingOptions, application_id, write_run_recording
from qualify.sinks.report import CHART_COLUMNS, compared_signals, render_run_page
from qualify.sinks.results import code_sha256

RESULT_FILE = "result.json"
SPEC_FILE = "spec.json"
# the files a run's result.json lists (with size and SHA-256), in the order it lists them
RUN_FILES = (
    SPEC_FILE,
    SIGNALS_FILE,
    CONTROLLER_FILE,
    PROFILE_FILE,
    BASELINE_FILE,
    MODEL_FILE,
    RECORDING_FILE,
)


def build(data: dict[str, Any]) -> tuple[Rig, Any, Scenario, SimOptions, RunContext]:
    """The simulation objects a run specification describes."""
    rig = Rig.model_validate(data["rig"])
    controller = ADAPTERS["controller"].validate_python(data["controller"])
    profile = ADAPTERS["profile"].validate_python(data["profile"]) if data.get("profile") else None
    load = ADAPTERS["load"].validate_python(data["load"]) if data.get("load") else None
    reference_spec = data.get("torque_reference")
    reference = SineTorqueReference.model_validate(reference_spec) if reference_spec else None
    simulation = data["simulation"]
    scenario = Scenario(
        duration_s=simulation.get("duration_s"),
        actuator=data["actuator"],
        profile=profile,
        load=load,
        torque_ref=sine_torque_reference(
            reference.amplitude_Nm, reference.frequency_Hz, reference.offset_Nm
        )
        if reference
        else None,
    )
    options = SimOptions(
        control_rate_Hz=simulation["control_rate_Hz"],
        substeps=simulation.get("substeps"),
        seed=data["seed"],
    )
    reject: tuple[float, ...] = ()
    if data["actuator"] == "prescribed" and getattr(profile, "type", None) == "sine":
        reject = (profile.frequency_Hz, 2 * profile.frequency_Hz)
    open_loop_frequency = None
    analytic = None
    if (
        isinstance(controller, OpenLoop)
        and controller.frequency_Hz > 0
        and data["actuator"] == "locked"
    ):
        open_loop_frequency = controller.frequency_Hz
        # u is the held sine: its fundamental carries the hold's half-sample delay
        hold = zero_order_hold(open_loop_frequency, 1.0 / options.control_rate_Hz)
        analytic = (
            locked_torque_per_volt(rig, open_loop_frequency)
            * hold
            * amplifier_response(rig, open_loop_frequency)
        )
    context = RunContext(
        reference_frequency_Hz=reference.frequency_Hz if reference else None,
        reject_Hz=reject,
        voltage_limit_V=rig.loading_motor.voltage_limit_V,
        continuous_current_A=rig.loading_motor.continuous_current_A,
        resistance_ohm=rig.loading_motor.resistance_ohm,
        open_loop_frequency_Hz=open_loop_frequency,
        analytic_torque_per_volt=analytic,
        sensor_response=torque_readout_response(rig, open_loop_frequency or 0.0),
    )
    return rig, controller, scenario, options, context


def judge(
    data: dict[str, Any], signals: pd.DataFrame, baseline: pd.DataFrame | None, context: RunContext
) -> list[dict[str, Any]]:
    """Evaluate the specification's criteria on a run's signals (``baseline``: the
    uncompensated loading motor's, for surplus suppression; a baseline criterion's accepted
    baseline is its own, :mod:`qualify.baselines`). A measured run's criteria see only the
    signals its log gives (:func:`qualify.measured.run.judge_measured`)."""
    results = []
    for criterion in data["criteria"]:
        ctx = context
        reading = criterion["reading"]
        if criterion["metric"] == "surplus_suppression_pct" and baseline is not None:
            w = window(baseline, criterion["start_s"], criterion["end_s"])
            peak = surplus_peak_Nm(w, replace(context, reading=reading))
            ctx = replace(context, baseline_surplus_peak_Nm=peak)
        accepted = criterion.get("baseline")
        if accepted is not None:
            try:
                ctx = replace(context, band=run_band(accepted))
            except QualifyError as exc:
                results.append({**not_evaluated([criterion], str(exc))[0], "baseline": accepted})
                continue
        if data.get("measured"):
            result = judge_measured(criterion, signals, ctx)
        else:
            result = evaluate(
                criterion["id"],
                criterion["metric"],
                criterion["limit"],
                criterion["start_s"],
                criterion["end_s"],
                signals,
                ctx,
                reading,
            ).as_dict()
        results.append(result | ({"baseline": accepted} if accepted else {}))
    return results


def record_header(spec: dict[str, Any]) -> dict[str, Any]:
    """The fields every run record starts with: from its specification (with the digest of
    the plug-ins it is simulated with, :func:`~qualify.plugins.plugins_sha256`, when the
    specification has it), and the SHA-256 of the code that runs it
    (:func:`~qualify.sinks.results.code_sha256`)."""
    keys = ("id", "index", "seed", "parameters", "inputs_sha256", "criteria_sha256")
    header = {key: spec[key] for key in keys}
    if "plugins_sha256" in spec:  # a run's specification from a campaign (not a re-judging)
        header["plugins_sha256"] = spec["plugins_sha256"]
    return {**header, "code_sha256": code_sha256()}


def error_record(spec: dict[str, Any], error: str) -> dict[str, Any]:
    """The record of a run that did not complete: every criterion ``error`` with the reason."""
    reason = f"the run did not complete: {error}"
    criteria = not_evaluated(spec["data"].get("criteria", []), reason)
    return {**record_header(spec), "verdict": ERROR, "criteria": criteria, "error": error}


def execute_run(
    spec: dict[str, Any],
    run_dir: str,
    campaign: str = "qualify",
    recording: RecordingOptions | None = None,
) -> dict[str, Any]:
    """Run one specification of ``campaign`` and write its files and its report page;
    returns the run record (never raises).

    ``recording`` None or disabled writes no Rerun recording. ``spec["detail"]`` (the
    fields of a :class:`~qualify.run.keep.Detail`; default: full) says whether the run
    keeps its full detail (signals at the storage rate, baseline, recording, page) or only
    its record (``detail: summary`` in it, and its signals at a low rate if asked).
    With ``spec["envelope_every"]`` (samples per bin) the returned record carries the run's
    envelope bins under ``_envelope`` (:func:`qualify.sinks.envelopes.contribution`; not
    stored in result.json); with ``spec["envelope_only"]`` it only simulates the run and
    returns those bins (:func:`envelope_only`), writing nothing.
    """
    hold_freed_memory()
    if spec.get("envelope_only"):
        return envelope_only(spec)
    directory = Path(run_dir)
    start = time.perf_counter()
    timing: dict[str, Any] = {}  # how the run was executed: record["timing"]
    signals = None
    lean = False  # whether ``signals`` holds the tracking signals alone
    scenario = None
    flight: dict[str, np.ndarray] | None = None
    extra: dict[str, np.ndarray] = {}
    model: pd.DataFrame | None = None  # a measured run's model check
    overlay: dict[str, np.ndarray] = {}  # its model signals, shown over the log's
    stored_every = 1
    detail = Detail(**spec["detail"]) if spec.get("detail") else Detail(True)
    bins = None
    record = record_header(spec)
    try:
        data = spec["data"]
        document = data
        try:  # spec.json says where each flight condition came from (file column or constant)
            rig, controller, scenario, options, context = build(data)
            document = {
                **data,
                "flight_conditions": flight_sources(scenario.profile, scenario.load),
            }
        finally:
            write_json(directory / SPEC_FILE, document, durable=False)
        if data.get("measured"):  # a rig log, not a simulation (qualify/measured/)
            record["measured"] = {
                "name": data["measured"]["name"],
                "file": data["measured"]["file"],
            }
            signals, flight, measured, model = read_measured(data, rig, controller, options)
            record["measured"].update(measured)
            substeps = None
        else:
            again: list[pd.DataFrame] = []  # the run simulated again with every signal

            def every_signal() -> pd.DataFrame:
                """The run simulated again recording every signal, once (the same numbers)."""
                if not again:
                    begun = time.perf_counter()
                    again.append(simulate(rig, controller, scenario, options).signals)
                    timing["simulate_s"] += time.perf_counter() - begun
                    timing["simulations"] += 1
                    LeanRuns.again += 1
                return again[0]

            lean = records_tracking_only(data, detail) and LeanRuns.pay()
            LeanRuns.runs += lean
            recorded = tracking(options) if lean else options
            result = simulate(rig, controller, scenario, recorded)
            timing.update(signals_recorded=recorded.signals, simulations=1)
            signals, substeps = result.signals, result.substeps
            timing["simulate_s"] = time.perf_counter() - start
        if isinstance(scenario.profile, RecordedProfile):  # columns.extra, resampled
            extra = scenario.profile.extra(signals.time_s.to_numpy())
        baseline = None
        if not data.get("measured") and any(
            c["metric"] == "surplus_suppression_pct" for c in data["criteria"]
        ):
            # what the criteria and the stored baseline read: the tracking signals
            baseline = simulate(rig, OpenLoop(), scenario, tracking(options)).signals
        timing["simulate_s"] = time.perf_counter() - start
        judged, simulated = time.perf_counter(), timing["simulate_s"]
        criteria, judged_on = judge_tracked(
            data, signals, baseline, context, every_signal if lean else None
        )
        if judged_on is not signals:  # judged on every signal after all
            signals, lean = judged_on, False
        verdict = worst_verdict([c["verdict"] for c in criteria])
        response = frequency_response(data["criteria"], signals, context)
        # less the time of a simulation again, which simulate_s counts
        timing["judge_s"] = time.perf_counter() - judged - (timing["simulate_s"] - simulated)
        full = detail.keeps(verdict)
        if full and lean:  # it did not pass: its detail is every signal, simulated again
            signals, lean = every_signal(), False
        stored = time.perf_counter()
        if spec.get("envelope_every") and enveloped(data):
            bins = contribution(signals, spec["envelope_every"])
        if flight is None and (full or detail.summary_every is not None):  # for what is stored
            flight = _flight(scenario, signals)
        if full:
            stored_every = _store_full(directory, data, spec, campaign, signals, baseline, flight)
            if extra:
                t = signals.time_s.to_numpy()
                write_profile_channels(directory, t, extra, campaign, spec, stored_every)
            if model is not None:
                rate = data["simulation"]["control_rate_Hz"]
                write_parquet(
                    directory / MODEL_FILE,
                    model,
                    file_metadata("model", campaign, spec, list(model.columns), rate),
                )
                overlay = {f"model_{c}": model[c].to_numpy() for c in MODEL_OVERLAYS}
        elif detail.summary_every is not None:
            write_run_signals(directory, signals, campaign, spec, detail.summary_every, flight)
        timing["store_s"] = time.perf_counter() - stored
        record.update(
            verdict=verdict,
            criteria=criteria,
            error=None,
            substeps=substeps,
            frequency_response=response,
        )
    except QualifyError as exc:
        record.update(error_record(spec, str(exc)))
    except Exception as exc:  # a bug or an unexpected failure: keep the diagnosis, go on
        last = traceback.extract_tb(exc.__traceback__)[-1]
        where = f"(at {Path(last.filename).name}:{last.lineno})"
        record.update(error_record(spec, f"{type(exc).__name__}: {exc} {where}"))
    full = detail.keeps(record["verdict"])
    record["detail"] = FULL if full else SUMMARY
    if full and flight is None and signals is not None:  # it failed after its simulation
        try:  # its recording and page show every signal and the flight conditions
            if lean:
                signals, lean = every_signal(), False
            flight = _flight(scenario, signals)
        except Exception:  # the run's error stands; they go without them
            flight = None
            if lean:  # it could not be simulated again: no signals rather than a few
                signals = None
    if full and recording is not None and recording.enabled:
        logged = time.perf_counter()
        try:
            write_run_recording(
                directory / RECORDING_FILE,
                application_id(campaign),
                record,
                spec["data"],
                signals.assign(**overlay) if overlay else signals,
                spec["data"]["simulation"]["control_rate_Hz"],
                recording,
                flight,
                extra,
                drawable_bands(record.get("criteria", [])),
            )
        except Exception as exc:  # the run's results stand; say why its recording is missing
            record["recording_error"] = f"{type(exc).__name__}: {exc}"
        timing["log_s"] = time.perf_counter() - logged
    record["files"] = {
        p.name: file_entry(p) for p in (directory / name for name in RUN_FILES) if p.is_file()
    }
    record["wall_s"] = time.perf_counter() - start
    record["timing"] = timing
    if full:
        rendered = time.perf_counter()
        try:  # from the signals in memory: the page is the one `qualify report` renders
            charted = None
            if signals is not None:  # the charted columns at the storage rate (not the table)
                names = [*CHART_COLUMNS, *compared_signals(record, signals.columns)]
                columns = {name: signals[name].to_numpy() for name in names}
                columns.update(flight or {})
                columns.update(overlay)
                charted = pd.DataFrame({name: v[::stored_every] for name, v in columns.items()})
            render_run_page(directory.parent.parent, campaign, record, charted)
        except Exception as exc:  # the run's results stand; `qualify report` can render it again
            record["report_error"] = f"{type(exc).__name__}: {exc}"
        timing["report_s"] = time.perf_counter() - rendered
    write_json(directory / RESULT_FILE, record, durable=False)
    if bins is not None:
        record["_envelope"] = bins
    return record


def _flight(scenario: Scenario, signals: pd.DataFrame) -> dict[str, np.ndarray]:
    """A simulated run's flight-condition columns (:func:`flight_series`)."""
    return flight_series(
        scenario.profile,
        scenario.load,
        signals.time_s.to_numpy(),
        signals.theta_a_meas_rad.to_numpy(),
    )


def judge_tracked(
    data: dict[str, Any],
    signals: pd.DataFrame,
    baseline: pd.DataFrame | None,
    context: RunContext,
    every_signal: Callable[[], pd.DataFrame] | None,
) -> tuple[list[dict[str, Any]], pd.DataFrame]:
    """:func:`judge`, and the signals it judged: ``signals``, or where they are the tracking
    signals alone (``every_signal`` given) and a criterion cannot be judged on them,
    ``every_signal()``: a plug-in metric that reads a column it does not declare (a
    KeyError, an AttributeError, or an ``error`` verdict) gets its verdict on every
    signal, whichever signals the run recorded."""
    try:
        criteria = judge(data, signals, baseline, context)
    except (KeyError, AttributeError):  # a missing column, by name or as an attribute
        if every_signal is None:
            raise
        signals = every_signal()
        return judge(data, signals, baseline, context), signals
    if every_signal is not None and any(c["verdict"] == ERROR for c in criteria):
        signals = every_signal()
        criteria = judge(data, signals, baseline, context)
    return criteria, signals


class LeanRuns:
    """This process's runs that recorded the tracking signals alone, and how many of them
    ran again with every signal (they failed, or a criterion read another column). The lean
    loop saves about a tenth of a run and a run again costs a whole one: past one in ten
    (from the 20th run on) the process's later runs record every signal. A run's numbers
    are the same either way."""

    runs = 0
    again = 0

    @classmethod
    def pay(cls) -> bool:
        """Whether recording the tracking signals alone still saves time in this process."""
        return cls.runs < 20 or 10 * cls.again <= cls.runs


def records_tracking_only(data: dict[str, Any], detail: Detail) -> bool:
    """Whether a simulated run needs only the TRACKING_SIGNALS (a loop about a tenth faster):
    it keeps no detail unless it fails (one that fails is simulated again with every signal:
    the same numbers), stores no signals, and its criteria read no other
    (:func:`read_tracking_only`)."""
    if detail.full or detail.summary_every is not None:
        return False
    return read_tracking_only(data["criteria"])


def read_tracking_only(criteria: list[dict[str, Any]]) -> bool:
    """Whether these criteria read only the TRACKING_SIGNALS (their metrics' declared
    columns; a baseline criterion may compare any signal)."""
    for criterion in criteria:
        columns = METRICS[criterion["metric"]].columns
        if criterion.get("baseline") or columns is None or not set(columns) <= _TRACKED:
            return False
    return True


_TRACKED = frozenset(TRACKING_SIGNALS)


def tracking(options: SimOptions) -> SimOptions:
    """``options`` recording the TRACKING_SIGNALS alone."""
    return replace(options, signals="tracking")


def envelope_only(spec: dict[str, Any]) -> dict[str, Any]:
    """A finished run's envelope bins, simulated again (deterministic: the same numbers) for a
    resumed campaign whose saved envelopes miss it; ``_envelope`` None if it cannot run."""
    out = {"index": spec["index"], "inputs_sha256": spec["inputs_sha256"], "envelope_only": True}
    try:
        rig, controller, scenario, options, _ = build(spec["data"])
        signals = simulate(rig, controller, scenario, tracking(options)).signals
        out["_envelope"] = contribution(signals, spec["envelope_every"])
    except Exception:  # it ran once to a record; the envelopes go without it
        out["_envelope"] = None
    return out


def _store_full(
    directory: Path,
    data: dict[str, Any],
    spec: dict[str, Any],
    campaign: str,
    signals: pd.DataFrame,
    baseline: pd.DataFrame | None,
    flight: dict[str, np.ndarray] | None,
) -> int:
    """Write a kept run's signals at the storage rate (and its baseline at the control rate);
    returns the storage's step in samples."""
    rate = data["simulation"]["control_rate_Hz"]
    if baseline is not None:  # stored at the control rate
        columns = ["time_s", "torque_ref_Nm", "torque_load_Nm", "torque_meas_Nm"]
        metadata = file_metadata("baseline", campaign, spec, columns, rate)
        write_parquet(directory / BASELINE_FILE, baseline[columns], metadata)
    stored_every = round(rate / (data["simulation"].get("storage_rate_Hz") or rate))
    write_run_signals(directory, signals, campaign, spec, stored_every, flight)
    return stored_every
