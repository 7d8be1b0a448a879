"""Rerun recordings of runs: where a reviewer goes from a red cell to the moment it went wrong.

One recording per run (recording id = run id, application id per campaign):

    /torque             T_r, T_L, T_L measured [Nm] (and a measured run's model) /torque/error [Nm]
    /actuator           theta_cmd, theta_a true and measured [deg] (and model) /actuator/error
    /actuator/drive     omega_a [deg/s], i_a [A], v_a [V]
    /loading_motor      theta_m [deg], omega_m true and estimated [rad/s], i_q, i_d [A], v_q [V]
    /drive_limits       current limit in force, I^2 t RMS [A], current / voltage limited (0/1)
    /friction           T_f [Nm], z [rad]
    /controller         u computed and applied [V], and the controller's diagnostics
    /flight/<quantity>  Mach, air speed [m/s], altitude [m], alpha [deg], q [kPa], C_h:
                        those the run has (docs/outputs.md), one entity each (their scales differ)
    /profile/<name>     a recorded profile's extra channels (columns.extra), as in its file
    /limits/{torque,actuator}/<criterion>       the limit of absolute-unit criteria, +-
    /baseline/<criterion>   a baseline criterion's band: the run's signal, the baseline's,
                            the band's lower and upper edge, at the baseline's samples
    /criteria                                   a text log entry at each criterion's worst time
    /meta/{run,specification}                   static documents

The layout (which views show what) is not in the runs' files but in the
campaign's blueprint file, ``<campaign>.rbl``, written once a campaign and
put at the head of the campaign's recording.

Each entity holds one series per instance (named in its SeriesLines). Time is
the "time" timeline in integer nanoseconds. Signals are logged at ``rate_Hz``
with min/max decimation: each bucket of samples contributes, for every series
of the entity, its minimum and its maximum at their own times (the entity's
rows are the union of those times), so every peak survives and every logged
point is an exact sample of the full-rate signal.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb
import rerun_bindings

from qualify.evaluate.baseline import BaselineBand
from qualify.evaluate.criteria import PASS
from qualify.io.files import atomic_path, atomic_write
from qualify.jit import jit
from qualify.sinks.decimation import mark_extremes
from qualify.sinks.envelopes import BY_NAME, STATISTICS
from qualify.sinks.envelopes import SIGNALS as ENVELOPED
from qualify.units import DEG_PER_RAD


class LoggedSeries(NamedTuple):
    """One logged series: its label (with unit), the signal column it shows (minus another
    column for an error), and the factor from SI to the unit shown (> 0)."""

    label: str
    column: str
    minus: str | None = None
    factor: float = 1.0

    def values(self, signals: pd.DataFrame) -> np.ndarray:
        """The full-rate values in the unit shown."""
        values = signals[self.column].to_numpy()
        if self.minus is not None:
            values = values - signals[self.minus].to_numpy()
        return values * self.factor


# LoggedSeries plotted together share an entity (one time column, one row per sample
# for all of them): a row costs more than its values in Rerun, and a campaign's
# recordings are most of its output. The controller's diagnostics join /controller.
GROUPS: dict[str, tuple[LoggedSeries, ...]] = {
    "/torque": (
        LoggedSeries("T_r [Nm]", "torque_ref_Nm"),
        LoggedSeries("T_L [Nm]", "torque_load_Nm"),
        LoggedSeries("T_L measured [Nm]", "torque_meas_Nm"),
    ),
    "/torque/error": (
        LoggedSeries("T_L - T_r [Nm]", "torque_load_Nm", "torque_ref_Nm"),
        LoggedSeries("T_L measured - T_r [Nm]", "torque_meas_Nm", "torque_ref_Nm"),
    ),
    "/actuator": (
        LoggedSeries("theta_cmd [deg]", "theta_cmd_rad", factor=DEG_PER_RAD),
        LoggedSeries("theta_a [deg]", "theta_a_rad", factor=DEG_PER_RAD),
        LoggedSeries("theta_a measured [deg]", "theta_a_meas_rad", factor=DEG_PER_RAD),
    ),
    "/actuator/error": (
        LoggedSeries("theta_a - theta_cmd [deg]", "theta_a_rad", "theta_cmd_rad", DEG_PER_RAD),
        LoggedSeries(
            "theta_a measured - theta_cmd [deg]", "theta_a_meas_rad", "theta_cmd_rad", DEG_PER_RAD
        ),
    ),
    "/actuator/drive": (
        LoggedSeries("omega_a [deg/s]", "omega_a_rad_s", factor=DEG_PER_RAD),
        LoggedSeries("i_a [A]", "i_a_A"),
        LoggedSeries("v_a [V]", "v_a_V"),
    ),
    "/loading_motor": (
        LoggedSeries("theta_m [deg]", "theta_m_rad", factor=DEG_PER_RAD),
        LoggedSeries("omega_m [rad/s]", "omega_m_rad_s"),
        LoggedSeries("omega_m estimated [rad/s]", "omega_m_est_rad_s"),
        LoggedSeries("i_q [A]", "i_q_A"),
        LoggedSeries("i_d [A]", "i_d_A"),
        LoggedSeries("v_q [V]", "v_q_V"),
    ),
    "/friction": (
        LoggedSeries("T_f [Nm]", "friction_Nm"),
        LoggedSeries("z [rad]", "bristle_z_rad"),
    ),
    "/drive_limits": (
        LoggedSeries("current limit [A]", "current_limit_A"),
        LoggedSeries("I2t RMS [A]", "i2t_rms_A"),
        LoggedSeries("current limited", "current_limited"),
        LoggedSeries("voltage limited", "voltage_limited"),
    ),
    "/controller": (LoggedSeries("u [V]", "u_V"), LoggedSeries("u applied [V]", "u_applied_V")),
}


# A measured run's model check (qualify/measured/model.py): the model's readings over the log's.
MODEL_SERIES = {
    "/torque": LoggedSeries("T_L measured, model [Nm]", "model_torque_meas_Nm"),
    "/actuator": LoggedSeries(
        "theta_a measured, model [deg]", "model_theta_a_meas_rad", factor=DEG_PER_RAD
    ),
}


# The flight conditions (qualify/loads/flight.py): logged when the run has them (not NaN).
FLIGHT_GROUPS: dict[str, tuple[LoggedSeries, ...]] = {
    "/flight/mach": (LoggedSeries("Mach", "mach"),),
    "/flight/airspeed": (LoggedSeries("air speed [m/s]", "airspeed_m_s"),),
    "/flight/altitude": (LoggedSeries("altitude [m]", "altitude_m"),),
    "/flight/alpha": (LoggedSeries("alpha [deg]", "alpha_rad", factor=DEG_PER_RAD),),
    "/flight/dynamic_pressure": (LoggedSeries("q [kPa]", "dynamic_pressure_Pa", factor=1e-3),),
    "/flight/hinge_moment_coeff": (LoggedSeries("C_h", "hinge_moment_coeff"),),
}
FLIGHT_VIEWS = {  # entity -> view name
    "/flight/mach": "Mach",
    "/flight/airspeed": "Air speed",
    "/flight/altitude": "Altitude",
    "/flight/alpha": "Angle of attack",
    "/flight/dynamic_pressure": "Dynamic pressure",
    "/flight/hinge_moment_coeff": "Hinge-moment coefficient",
}


def flight_groups(flight: dict[str, np.ndarray] | None) -> dict[str, tuple[LoggedSeries, ...]]:
    """The flight entities a run logs: those whose column it has (finite, not NaN), and
    ``/profile/<name>`` for each extra channel (``extra:<name>``) of its recorded profile."""
    present = {name for name, v in (flight or {}).items() if v.size and np.isfinite(v).all()}
    groups = {
        entity: series
        for entity, series in FLIGHT_GROUPS.items()
        if all(s.column in present for s in series)
    }
    for column in sorted(c for c in present if c.startswith("extra:")):
        name = column.removeprefix("extra:")
        groups[f"/profile/{name}"] = (LoggedSeries(name, column),)
    return groups


def logged_groups(columns: list[str]) -> dict[str, tuple[LoggedSeries, ...]]:
    """The entities of a recording and their series, given the signal table's columns."""
    diagnostics = tuple(
        LoggedSeries(c.removeprefix("ctrl_"), c) for c in columns if c.startswith("ctrl_")
    )
    groups = {**GROUPS, "/controller": GROUPS["/controller"] + diagnostics}
    for entity, series in MODEL_SERIES.items():  # a measured run's model check, in its view
        if series.column in columns:
            groups[entity] += (series,)
    return groups


LIMIT_LINES = {  # metric -> (entity group, factor from the metric's unit to the unit shown)
    "torque_max_Nm": ("torque", 1.0),
    "surplus_peak_Nm": ("torque", 1.0),
    "position_max_deg": ("actuator", 1.0),
}


def application_id(campaign: str) -> str:
    """The Rerun application id of a campaign's recordings."""
    return f"qualify-{campaign}"


@dataclass(frozen=True)
class RecordingOptions:
    """Whether to log runs to Rerun, and at what rate."""

    enabled: bool = True
    rate_Hz: float = 1000.0


def logging_disabled_by_environment() -> bool:
    """Rerun's own switch: RERUN=off silently disables saving."""
    return os.environ.get("RERUN", "").strip().lower() in {"off", "0", "false", "no"}


BLOCK_BUCKETS = 256  # buckets of an entity marked and gathered together, while cached


@jit
def entity_rows(
    table: np.ndarray,
    columns: np.ndarray,
    minus: np.ndarray,
    factors: np.ndarray,
    bucket: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Samples kept for an entity and its values there: (indices, rows x series).

    LoggedSeries s is ``(table[columns[s]] - table[minus[s]]) * factors[s]`` (no
    subtraction where ``minus[s] < 0``); the kept samples are the union of
    every series' bucket minima and maxima (:func:`mark_extremes`), found
    before scaling, which a positive factor does not move. A block of
    buckets at a time, all series: the table is larger than the cache, and
    a block's kept rows are gathered while its samples are still there.
    """
    n = table.shape[1]
    count = columns.shape[0]
    block = max(bucket, 1) * BLOCK_BUCKETS
    capacity = n if bucket <= 2 else min(n, 2 * count * -(-n // bucket))
    keep = np.empty(capacity, np.int64)
    shown = np.empty((capacity, count))
    logged = np.zeros(block, dtype=np.bool_)
    difference = np.empty(block)
    rows = 0
    for first in range(0, n, block):
        size = min(block, n - first)
        for s in range(count):
            if minus[s] >= 0:
                for i in range(size):
                    difference[i] = table[columns[s], first + i] - table[minus[s], first + i]
                mark_extremes(difference[:size], bucket, logged[:size])
            else:
                mark_extremes(table[columns[s], first : first + size], bucket, logged[:size])
        for i in range(size):
            if not logged[i]:
                continue
            logged[i] = False
            j = first + i
            keep[rows] = j
            for s in range(count):
                value = table[columns[s], j]
                if minus[s] >= 0:
                    value = value - table[minus[s], j]
                shown[rows, s] = value * factors[s]
            rows += 1
    return keep[:rows], shown[:rows]


ENVELOPE_RECORDING = "envelopes"  # the recording id of the campaign file's envelopes


def blueprint() -> rrb.Blueprint:
    """The layout a reviewer starts from: tracking, errors against limits, internals."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(
                    name="Torque tracking",
                    origin="/torque",
                    contents=["/torque"],
                ),
                rrb.TimeSeriesView(
                    name="Torque error and limits",
                    origin="/",
                    contents=["/torque/error", "/limits/torque/**"],
                ),
                rrb.TimeSeriesView(
                    name="Position tracking",
                    origin="/actuator",
                    contents=["/actuator"],
                ),
                rrb.TimeSeriesView(
                    name="Position error and limits",
                    origin="/",
                    contents=["/actuator/error", "/limits/actuator/**"],
                ),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="Controller", origin="/controller"),
                rrb.TimeSeriesView(name="Actuator drive", origin="/actuator/drive"),
                rrb.TimeSeriesView(name="Loading motor", origin="/loading_motor"),
                rrb.TimeSeriesView(name="Friction", origin="/friction"),
                rrb.TimeSeriesView(name="Drive limits", origin="/drive_limits"),
                rrb.Tabs(
                    *(rrb.TimeSeriesView(name=n, origin=e) for e, n in FLIGHT_VIEWS.items()),
                    rrb.TimeSeriesView(name="Recorded channels", origin="/profile"),
                    name="Flight conditions",
                ),
                rrb.Tabs(
                    *(
                        rrb.TimeSeriesView(
                            name=f"Envelope: {s.label}", origin=f"/envelope/{s.name}"
                        )
                        for s in ENVELOPED
                    ),
                    name="Envelopes (the campaign's recording)",
                ),
                rrb.TextLogView(name="Criteria (worst points)", origin="/criteria"),
                rrb.TextDocumentView(name="Run", origin="/meta/run"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _send(
    rec: rr.RecordingStream,
    entity: str,
    series: tuple[LoggedSeries, ...],
    table: np.ndarray,
    rows: dict[str, int],
    t_ns: np.ndarray,
    bucket: int,
) -> None:
    """Log an entity's series at the union of their buckets' extremes.

    ``table`` is the signal table as signals x samples, ``rows`` its row of each column.
    """
    keep, shown = entity_rows(
        table,
        np.array([rows[s.column] for s in series]),
        np.array([rows[s.minus] if s.minus is not None else -1 for s in series]),
        np.array([s.factor for s in series]),
        bucket,
    )
    rec.log(entity, rr.SeriesLines(names=[s.label for s in series]), static=True)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("time", duration=t_ns[keep].astype("timedelta64[ns]"))],
        columns=rr.Scalars.columns(scalars=shown),
    )


def _run_document(record: dict[str, Any]) -> str:
    lines = [
        f"# Run {record['id']}: {record['verdict'].upper()}",
        "",
        f"seed: {record['seed']}",
        "",
    ]
    if record.get("error"):
        lines += [f"**error:** {record['error']}", ""]
    if record.get("parameters"):
        lines += ["| parameter | value |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in record["parameters"].items()]
        lines.append("")
    if record.get("criteria"):
        lines += [
            "| criterion | metric | value | limit | margin | verdict |",
            "|---|---|---|---|---|---|",
        ]
        for c in record["criteria"]:
            value = "n/a" if c["value"] is None else f"{c['value']:.4g} {c['unit']}"
            margin = "n/a" if c["margin"] is None else f"{c['margin']:.4g}"
            lines.append(
                f"| {c['id']} | {c['metric']} | {value} | {c['limit']:.4g} {c['unit']} | "
                f"{margin} | {c['verdict']} |"
            )
    return "\n".join(lines)


def write_run_recording(
    path: Path,
    application: str,
    record: dict[str, Any],
    spec: dict[str, Any],
    signals: pd.DataFrame | None,
    control_rate_Hz: float,
    options: RecordingOptions,
    flight: dict[str, np.ndarray] | None = None,
    extra: dict[str, np.ndarray] | None = None,
    bands: dict[str, BaselineBand] | None = None,
) -> None:
    """Write one run's recording to ``path`` (atomically: a temporary file, then a rename).

    ``flight`` holds the run's flight-condition series (NaN where it has none), ``extra``
    its recorded profile's extra channels, both on the signals' rows; ``bands`` the bands
    of its baseline criteria, by criterion id.

    The file holds the run's data only; its layout is the campaign's blueprint
    file (:func:`write_blueprint`), which the viewer applies to every recording
    of the same application id opened with it.
    """
    rerun_bindings.cleanup_if_forked_child()  # a forked worker forgets its parent's streams
    # Recorded in memory and written by qualify: the SDK's file sink (0.41) blocks forever
    # on a full disk, where this write fails with ENOSPC like any other.
    with rr.RecordingStream(application, recording_id=record["id"]) as rec:
        storage = rerun_bindings.memory_recording(recording=rec.to_native())
        try:
            series = {**(flight or {}), **{f"extra:{k}": v for k, v in (extra or {}).items()}}
            _log_contents(rec, record, spec, signals, control_rate_Hz, options, series)
            if signals is not None:
                for cid, band in (bands or {}).items():
                    _log_band(rec, cid, band, signals, options)
            data = storage.drain_as_bytes()
        finally:  # else the memory sink keeps the stream, its two threads and its data
            rec.disconnect()
    # The SDK keeps a dropped stream (two threads and its buffers, ~4 MB a run
    # here) until asked to clean up, and cleans up only streams nobody
    # references; a worker writes thousands of recordings. A worker forked from
    # a process that still holds a live stream cannot flush that one, and the
    # clean-up then fails; this run's data is complete anyway.
    del rec, storage
    with contextlib.suppress(RuntimeError):
        release_finished_recordings()
    atomic_write(path, lambda handle: handle.write(data), durable=False)


def release_finished_recordings() -> None:
    """Drop the SDK's finished streams in this process, e.g. before forking workers (a forked
    worker cannot flush a stream it inherited, and its clean-up would then fail)."""
    rerun_bindings.flush_and_cleanup_orphaned_recordings()


def write_blueprint(path: Path, application: str) -> None:
    """Write the campaign's layout (:func:`blueprint`) as a Rerun blueprint file (``.rbl``),
    atomically.

    What ``Blueprint.save`` does, except that the stream is disconnected
    afterwards: the SDK (0.41) never releases it otherwise.
    """
    native = rerun_bindings.new_blueprint(
        application_id=application,
        make_default=False,
        make_thread_default=False,
        default_enabled=True,
    )
    stream = rr.RecordingStream._from_native(native)
    try:
        stream.set_time("blueprint", sequence=0)
        blueprint()._log_to_stream(stream)
        with atomic_path(path) as tmp:
            rerun_bindings.save_blueprint(str(tmp), stream.to_native())
    finally:
        stream.disconnect()


ENVELOPE_HEADROOM_BYTES = 8 << 20  # free disk the campaign recording asks for, at least


def write_envelope_recording(path: Path, application: str, envelopes: pd.DataFrame | None) -> None:
    """The campaign's recording (atomically): its layout (:func:`blueprint`) and, as
    recording ``envelopes``, each signal's min / p5 / p50 / p95 / max over the runs
    (``envelopes.parquet``'s table; None: the layout alone). The runs' recordings stay in
    their own files (``runs/<id>/recording.rrd``), opened with it by ``qualify view``.

    Raises OSError (ENOSPC) beforehand when the disk has less room than the file could take:
    the SDK's file sink (0.41) blocks forever on a full disk instead of failing."""
    size = 0 if envelopes is None else int(envelopes.memory_usage(deep=True).sum())
    needed = max(ENVELOPE_HEADROOM_BYTES, 4 * size)
    free = shutil.disk_usage(path.parent).free
    if free < needed:
        raise OSError(errno.ENOSPC, f"{free / 1e6:.1f} MB free, {needed / 1e6:.1f} MB needed", path)
    rerun_bindings.cleanup_if_forked_child()
    with atomic_path(path) as tmp:
        with rr.RecordingStream(application, recording_id=ENVELOPE_RECORDING) as rec:
            rec.save(tmp, default_blueprint=blueprint())
            rec.send_recording_name("envelopes over the runs")
            for name, frame in () if envelopes is None else envelopes.groupby("signal"):
                factor = BY_NAME[name].factor
                entity = f"/envelope/{name}"
                statistics = list(STATISTICS)
                rec.log(entity, rr.SeriesLines(names=statistics), static=True)
                t_ns = np.round(frame.time_s.to_numpy() * 1e9).astype(np.int64)
                rec.send_columns(
                    entity,
                    indexes=[rr.TimeColumn("time", duration=t_ns.astype("timedelta64[ns]"))],
                    columns=rr.Scalars.columns(scalars=frame[statistics].to_numpy() * factor),
                )
        del rec
        with contextlib.suppress(RuntimeError):
            release_finished_recordings()


def _log_contents(
    rec: rr.RecordingStream,
    record: dict[str, Any],
    spec: dict[str, Any],
    signals: pd.DataFrame | None,
    control_rate_Hz: float,
    options: RecordingOptions,
    flight: dict[str, np.ndarray] | None = None,
) -> None:
    """Everything one run's recording holds, logged to ``rec``; ``flight`` has the flight
    conditions and the profile's extra channels (``extra:<name>``)."""
    rec.send_recording_name(record["id"])
    rec.send_property(
        "run",
        rr.AnyValues(id=[record["id"]], seed=[record["seed"]], verdict=[record["verdict"]]),
    )
    if record.get("criteria"):
        criteria = record["criteria"]
        rec.send_property(
            "criteria",
            rr.AnyValues(
                id=[c["id"] for c in criteria],
                value=[np.nan if c["value"] is None else c["value"] for c in criteria],
                limit=[c["limit"] for c in criteria],
                verdict=[c["verdict"] for c in criteria],
            ),
        )
    rec.log(
        "/meta/run",
        rr.TextDocument(_run_document(record), media_type="text/markdown"),
        static=True,
    )
    rec.log(
        "/meta/specification",
        rr.TextDocument(json.dumps(spec, indent=1, sort_keys=True, default=str)),
        static=True,
    )
    if signals is not None:
        t_ns = np.round(signals.time_s.to_numpy() * 1e9).astype(np.int64)
        bucket = max(1, round(2 * control_rate_Hz / options.rate_Hz))
        table = np.ascontiguousarray(signals.to_numpy().T)  # the kernel's buffer: no copy
        rows = {name: i for i, name in enumerate(signals.columns)}
        for entity, series in logged_groups(list(signals.columns)).items():
            _send(rec, entity, series, table, rows, t_ns, bucket)
        flown = flight_groups(flight)
        if flown:
            names = sorted({s.column for series in flown.values() for s in series})
            values = np.ascontiguousarray(np.vstack([flight[name] for name in names]))
            places = {name: i for i, name in enumerate(names)}
            for entity, series in flown.items():
                _send(rec, entity, series, values, places, t_ns, bucket)
        _log_limits(rec, spec, signals)
    for c in record.get("criteria", []):
        if c.get("time_s") is None:
            continue
        rec.set_time("time", duration=np.timedelta64(round(c["time_s"] * 1e9), "ns"))
        level = rr.TextLogLevel.ERROR if c["verdict"] != PASS else rr.TextLogLevel.INFO
        value = "n/a" if c["value"] is None else f"{c['value']:.4g}"
        text = (
            f"{c['id']} worst: {c['metric']} = {value} {c['unit']} "
            f"(limit {c['limit']:.4g}) {c['verdict']}"
        )
        rec.log("/criteria", rr.TextLog(text, level=level))


def _log_band(
    rec: rr.RecordingStream,
    criterion: str,
    band: BaselineBand,
    signals: pd.DataFrame,
    options: RecordingOptions,
) -> None:
    """A baseline criterion's band as ``/baseline/<criterion>``, min/max decimated."""
    if band.time_s.size < 2 or band.signal not in signals.columns:
        return
    run = np.interp(band.time_s, signals.time_s.to_numpy(), signals[band.signal].to_numpy())
    table = np.ascontiguousarray(np.vstack([run, band.baseline, band.lower, band.upper]))
    names = ("run", "baseline", "lower", "upper")
    series = tuple(LoggedSeries(f"{band.signal} {name}", name) for name in names)
    rate_Hz = 1.0 / float(band.time_s[1] - band.time_s[0])
    t_ns = np.round(band.time_s * 1e9).astype(np.int64)
    bucket = max(1, round(2 * rate_Hz / options.rate_Hz))
    rows = {name: i for i, name in enumerate(names)}
    _send(rec, f"/baseline/{criterion}", series, table, rows, t_ns, bucket)


def _log_limits(rec: rr.RecordingStream, spec: dict[str, Any], signals: pd.DataFrame) -> None:
    end = float(signals.time_s.iloc[-1])
    for criterion in spec["criteria"]:
        if criterion["metric"] not in LIMIT_LINES:
            continue
        group, factor = LIMIT_LINES[criterion["metric"]]
        start = criterion["start_s"]
        stop = criterion["end_s"] if criterion["end_s"] is not None else end
        times = np.array([round(start * 1e9), round(stop * 1e9)], dtype="int64").astype(
            "timedelta64[ns]"
        )
        limit = criterion["limit"] * factor
        for sign, suffix in ((1.0, "upper"), (-1.0, "lower")):
            entity = f"/limits/{group}/{criterion['id']}/{suffix}"
            rec.log(
                entity,
                rr.SeriesLines(names=f"{criterion['id']} limit", colors=[220, 40, 40]),
                static=True,
            )
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn("time", duration=times)],
                columns=rr.Scalars.columns(scalars=np.full(2, sign * limit)),
            )
