"""Rerun recordings of runs: where a reviewer goes from a red cell to the moment it went wrong.

One recording per run (recording id = run id, application id per campaign):

    /torque/{reference,load,measured,error}     [Nm]
    /actuator/{command,position,error}          [deg]   /actuator/{speed,current,voltage}
    /loading_motor/{angle,speed,current_q,current_d,voltage_q}
    /friction/{torque,bristle}
    /controller/output [V] and /controller/<internal> (the controller's diagnostics)
    /limits/{torque,actuator}/<criterion>       the limit of absolute-unit criteria, +-
    /criteria                                   a text log entry at each criterion's worst time
    /meta/{run,specification}                   static documents

Time is the "time" timeline in integer nanoseconds. Signals are logged at
``rate_Hz`` with min/max decimation: each bucket of samples contributes its
minimum and its maximum at their own times, so every peak survives and every
logged point is an exact sample of the full-rate signal.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb

from qualify.units import DEG_PER_RAD

RECORDING_FILE = "recording.rrd"

# entity path, signal column, label, factor from SI to the unit shown
CHANNELS: tuple[tuple[str, str, str, float], ...] = (
    ("/torque/reference", "torque_ref_Nm", "T_r [Nm]", 1.0),
    ("/torque/load", "torque_load_Nm", "T_L [Nm]", 1.0),
    ("/torque/measured", "torque_meas_Nm", "T_L measured [Nm]", 1.0),
    ("/actuator/command", "theta_cmd_rad", "theta_cmd [deg]", DEG_PER_RAD),
    ("/actuator/position", "theta_a_rad", "theta_a [deg]", DEG_PER_RAD),
    ("/actuator/speed", "omega_a_rad_s", "omega_a [deg/s]", DEG_PER_RAD),
    ("/actuator/current", "i_a_A", "i_a [A]", 1.0),
    ("/actuator/voltage", "v_a_V", "v_a [V]", 1.0),
    ("/loading_motor/angle", "theta_m_rad", "theta_m [deg]", DEG_PER_RAD),
    ("/loading_motor/speed", "omega_m_rad_s", "omega_m [rad/s]", 1.0),
    ("/loading_motor/current_q", "i_q_A", "i_q [A]", 1.0),
    ("/loading_motor/current_d", "i_d_A", "i_d [A]", 1.0),
    ("/loading_motor/voltage_q", "v_q_V", "v_q [V]", 1.0),
    ("/friction/torque", "friction_Nm", "T_f [Nm]", 1.0),
    ("/friction/bristle", "bristle_z_rad", "z [rad]", 1.0),
    ("/controller/output", "u_V", "u [V]", 1.0),
)
DERIVED = {
    "/torque/error": ("T_L - T_r [Nm]", lambda s: (s.torque_load_Nm - s.torque_ref_Nm).to_numpy()),
    "/actuator/error": (
        "theta_a - theta_cmd [deg]",
        lambda s: ((s.theta_a_rad - s.theta_cmd_rad) * DEG_PER_RAD).to_numpy(),
    ),
}
LIMIT_LINES = {  # metric -> (entity group, factor from the metric's unit to the unit shown)
    "torque_max_Nm": ("torque", 1.0),
    "surplus_peak_Nm": ("torque", 1.0),
    "position_max_deg": ("actuator", 1.0),
}


@dataclass(frozen=True)
class RecordingOptions:
    """Whether to log runs to Rerun, and at what rate."""

    enabled: bool = True
    rate_Hz: float = 1000.0


def logging_disabled_by_environment() -> bool:
    """Rerun's own switch: RERUN=off silently disables saving."""
    return os.environ.get("RERUN", "").strip().lower() in {"off", "0", "false", "no"}


def minmax_indices(values: np.ndarray, bucket: int) -> np.ndarray:
    """Indices of each bucket's minimum and maximum, in time order (all indices if bucket <= 2)."""
    n = values.size
    if bucket <= 2 or n <= bucket:
        return np.arange(n)
    whole = n // bucket * bucket
    blocks = values[:whole].reshape(-1, bucket)
    offsets = np.arange(0, whole, bucket)
    lo = offsets + np.argmin(blocks, axis=1)
    hi = offsets + np.argmax(blocks, axis=1)
    if whole < n:  # the last, partial bucket
        tail = values[whole:]
        lo = np.append(lo, whole + np.argmin(tail))
        hi = np.append(hi, whole + np.argmax(tail))
    # buckets are in order: each contributes its earlier extreme, then its later one
    pairs = np.empty((lo.size, 2), dtype=np.int64)
    pairs[:, 0] = np.minimum(lo, hi)
    pairs[:, 1] = np.maximum(lo, hi)
    keep = np.ones((lo.size, 2), dtype=bool)
    keep[:, 1] = pairs[:, 1] != pairs[:, 0]  # a flat bucket: one point
    return pairs[keep]


def blueprint() -> rrb.Blueprint:
    """The layout a reviewer starts from: tracking, errors against limits, internals."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(
                    name="Torque tracking",
                    origin="/torque",
                    contents=["/torque/reference", "/torque/load", "/torque/measured"],
                ),
                rrb.TimeSeriesView(
                    name="Torque error and limits",
                    origin="/",
                    contents=["/torque/error", "/limits/torque/**"],
                ),
                rrb.TimeSeriesView(
                    name="Position tracking",
                    origin="/actuator",
                    contents=["/actuator/command", "/actuator/position"],
                ),
                rrb.TimeSeriesView(
                    name="Position error and limits",
                    origin="/",
                    contents=["/actuator/error", "/limits/actuator/**"],
                ),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="Controller", origin="/controller"),
                rrb.TimeSeriesView(name="Loading motor", origin="/loading_motor"),
                rrb.TimeSeriesView(name="Friction", origin="/friction"),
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
    label: str,
    t_ns: np.ndarray,
    values: np.ndarray,
    bucket: int,
) -> None:
    keep = minmax_indices(values, bucket)
    rec.log(entity, rr.SeriesLines(names=label), static=True)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("time", duration=t_ns[keep].astype("timedelta64[ns]"))],
        columns=rr.Scalars.columns(scalars=values[keep]),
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
    application_id: str,
    record: dict[str, Any],
    spec: dict[str, Any],
    signals: pd.DataFrame | None,
    control_rate_Hz: float,
    options: RecordingOptions,
) -> None:
    """Write one run's recording to ``path`` (atomically: a temporary file, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.unlink(missing_ok=True)
    with rr.RecordingStream(application_id, recording_id=record["id"]) as rec:
        rec.save(str(tmp), default_blueprint=blueprint())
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
            for entity, column, label, factor in CHANNELS:
                _send(rec, entity, label, t_ns, signals[column].to_numpy() * factor, bucket)
            for entity, (label, compute) in DERIVED.items():
                _send(rec, entity, label, t_ns, compute(signals), bucket)
            for column in (c for c in signals.columns if c.startswith("ctrl_")):
                name = column.removeprefix("ctrl_")
                _send(rec, f"/controller/{name}", name, t_ns, signals[column].to_numpy(), bucket)
            _log_limits(rec, spec, signals)
        for c in record.get("criteria", []):
            if c.get("time_s") is None:
                continue
            rec.set_time("time", duration=np.timedelta64(round(c["time_s"] * 1e9), "ns"))
            level = rr.TextLogLevel.ERROR if c["verdict"] != "pass" else rr.TextLogLevel.INFO
            value = "n/a" if c["value"] is None else f"{c['value']:.4g}"
            text = (
                f"{c['id']} worst: {c['metric']} = {value} {c['unit']} "
                f"(limit {c['limit']:.4g}) {c['verdict']}"
            )
            rec.log("/criteria", rr.TextLog(text, level=level))
    os.replace(tmp, path)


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


class RecordingMerge:
    """``rerun rrd merge`` of the runs' recordings into one file, running in the background.

    ``start`` launches it; ``finish`` waits, checks it and renames the result
    into place (so the campaign file is complete or absent, never partial).
    """

    def __init__(self, parts: list[Path], target: Path) -> None:
        self.target = target
        self.tmp = target.with_name(f".{target.name}.tmp")
        self.tmp.unlink(missing_ok=True)
        command = [
            sys.executable,
            "-m",
            "rerun_cli",
            "rrd",
            "merge",
            *map(str, parts),
            "-o",
            str(self.tmp),
        ]
        self.process = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )

    def finish(self) -> None:
        """Wait for the merge; raise if it failed."""
        _, stderr = self.process.communicate()
        if self.process.returncode != 0 or not self.tmp.is_file():
            self.tmp.unlink(missing_ok=True)
            raise RuntimeError(f"rerun rrd merge failed: {stderr.strip()[-500:]}")
        os.replace(self.tmp, self.target)
