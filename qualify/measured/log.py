"""Read one rig log into the signal table a simulated run has, after checking it.

The file is read by :mod:`qualify.profiles.readers` (CSV, Parquet, TDMS, MDF4)
and its time stamps checked as a recorded profile's are (strictly
increasing, at least 4 samples, no gap above ``max_gap_s``). Then every
mapped channel is checked (finite numbers, an angle within half a turn, no
clipped torque or current) and resampled linearly onto the control grid
from the channels' first common time stamp, so that metrics, criteria,
outputs and plots read it like a simulated run. Signals the log does not
give are NaN in the table; :func:`qualify.measured.run.judge_measured`
makes the criteria that need them errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from qualify.measured.spec import FACTORS, QUANTITIES, MeasuredSpec
from qualify.profiles.readers import FORMAT_NAMES, Column, ProfileError, Table, format_of
from qualify.profiles.readers import read_table as read_file_table
from qualify.profiles.recorded import _check_time, _column, _finite, _spelled, _word
from qualify.rig import Rig
from qualify.sim.signals import FLIGHT_NAMES, SIGNAL_NAMES
from qualify.units import DEG_PER_RAD


class LogError(ProfileError):
    """A rig log is missing, malformed or corrupt: nothing is judged on it."""


# readings from analog sensors, which carry noise: a run of equal samples at the extreme is
# a clipped reading (an encoder angle holds still legitimately, a command is flat by design)
_CLIPPED_WHEN_FLAT = ("torque", "current", "actuator_current")
# how files spell the units recorded profiles do not have (TDMS unit_string, MDF4 unit)
_SPELLINGS = {
    "Nm": {"nm", "n m", "n*m", "n.m", "n·m", "newton metre", "newton meter"},
    "kNm": {"knm", "kn m", "kn*m", "kn.m", "kn·m"},
    "V": {"v", "volt", "volts"},
    "mV": {"mv"},
    "A": {"a", "amp", "amps", "ampere", "amperes"},
    "mA": {"ma"},
}
RATIO_WARNING = 20.0  # a measured channel spanning this many times its reference's range


@dataclass(frozen=True)
class MeasuredLog:
    """A checked log on the control grid: the signal table (NaN where the log gives
    nothing), the flight columns, which file column gave each quantity, warnings."""

    file: Path
    signals: pd.DataFrame
    flight: dict[str, np.ndarray]
    channels: dict[str, str]
    start_s: float  # the log's time of the grid's first sample
    warnings: list[str] = field(default_factory=list)

    @property
    def given(self) -> list[str]:
        """The signal and flight columns the log fills."""
        return [QUANTITIES[q][0] for q in self.channels if q != "time"]


def _declared(unit: str | None) -> str | None:
    """Our spelling of the unit a file declares for a channel (None when it is none of ours)."""
    ours = _spelled(unit)
    if ours is not None or not unit:
        return ours
    text = unit.strip().strip("[]()").strip().lower()
    return next((u for u, spellings in _SPELLINGS.items() if text in spellings), None)


def _finite_at(table: Table, column: Column, name: str, times: np.ndarray) -> None:
    bad = np.flatnonzero(~np.isfinite(column.values))
    if bad.size:
        i = bad[0]
        raise LogError(
            f"{table.where(i)}: {_word(table)} {name!r}: not a number ({column.text(i)}) at "
            f"t = {times[i]:g} s; a log with missing samples is not judged"
        )


def _not_clipped(
    table: Table, name: str, values: np.ndarray, times: np.ndarray, unit: str, samples: int
) -> None:
    """No run of ``samples`` equal values at the channel's maximum or minimum."""
    high, low = float(values.max()), float(values.min())
    if high == low:
        return
    for extreme, word in ((high, "maximum"), (low, "minimum")):
        at = np.concatenate(([False], values == extreme, [False]))
        edges = np.flatnonzero(np.diff(at.astype(np.int8)))
        starts, ends = edges[::2], edges[1::2]
        longest = int(np.argmax(ends - starts))
        if ends[longest] - starts[longest] >= samples:
            i = int(starts[longest])
            raise LogError(
                f"{table.where(i)}: {_word(table)} {name!r}: at its {word} {extreme:g} {unit} "
                f"for {ends[longest] - starts[longest]} samples from t = {times[i]:g} s: a "
                f"clipped reading (sensor or converter at its range; flat_top_samples: "
                f"{samples}); a log with a saturated channel is not judged"
            )


def _span(values: np.ndarray) -> float:
    return float(np.max(values) - np.min(values))


def _plausibility(
    file: Path,
    si: dict[str, np.ndarray],
    stamps: dict[str, np.ndarray],
    columns: dict[str, str],
    rig: Rig,
) -> list[str]:
    """Warnings for values a rig cannot have, or a channel far off its reference: a unit
    declared wrongly (rad as deg is a factor of 57.3)."""
    warnings = []
    motor = rig.loading_motor
    bounds = {
        "torque": (2.0 * motor.torque_constant_Nm_per_A * motor.current_limit_A, "Nm"),
        "torque_ref": (2.0 * motor.torque_constant_Nm_per_A * motor.current_limit_A, "Nm"),
        "current": (2.0 * motor.current_limit_A, "A"),
        "actuator_current": (2.0 * rig.actuator.current_limit_A, "A"),
        "u": (2.0 * motor.voltage_limit_V / motor.amplifier_gain_V_per_V, "V"),
    }
    for quantity, (bound, unit) in bounds.items():
        if quantity not in si:
            continue
        i = int(np.argmax(np.abs(si[quantity])))
        if abs(si[quantity][i]) > bound:
            warnings.append(
                f"{file}: channel {columns[quantity]!r}: {si[quantity][i]:.4g} {unit} at "
                f"t = {stamps[quantity][i]:g} s, more than twice what this rig can give "
                f"({bound / 2:.4g} {unit}); is units.{quantity} right?"
            )
    for measured, reference in (("angle", "command"), ("torque", "torque_ref")):
        if measured not in si or reference not in si:
            continue
        spans = _span(si[measured]), _span(si[reference])
        if min(spans) == 0.0:
            continue
        ratio = spans[0] / spans[1]
        if ratio > RATIO_WARNING or ratio < 1.0 / RATIO_WARNING:
            radians = (
                f" (rad declared as deg, or deg as rad, is a factor of {DEG_PER_RAD:.1f})"
                if QUANTITIES[measured][1] == "angle"
                else ""
            )
            warnings.append(
                f"{file}: channel {columns[measured]!r} spans {ratio:.3g} times the range of "
                f"{columns[reference]!r}: is one of units.{measured} and units.{reference} "
                f"wrong{radians}?"
            )
    return warnings


def read_log(spec: MeasuredSpec, file: Path, rig: Rig, rate_Hz: float) -> MeasuredLog:
    """The log at ``file`` checked and resampled onto the grid of ``rate_Hz``; raises
    :class:`LogError` (or the readers' ProfileError) naming the file, channel and time."""
    kind = format_of(file, spec.format)
    if kind is None:
        raise LogError(f"{file}: cannot tell the format from its suffix; give `format:`")
    if spec.columns.time is None and kind in ("csv", "parquet"):
        raise LogError(f"{file}: columns.time: required for a {FORMAT_NAMES[kind]} file")
    if spec.columns.time is not None and kind == "mdf4":
        raise LogError(
            f"{file}: columns.time: an MDF4 channel carries its own time stamps; leave "
            "columns.time out"
        )
    group = spec.tdms.group if spec.tdms is not None else None
    table = read_file_table(file, kind, spec.csv, group)
    try:
        return _read(spec, table, rig, rate_Hz)
    finally:
        table.close()


def _read(spec: MeasuredSpec, table: Table, rig: Rig, rate_Hz: float) -> MeasuredLog:
    path, word = table.path, _word(table)
    mapped = spec.columns.mapped()
    read = {q: _column(table, f"columns.{q}", name) for q, name in mapped.items()}
    units = {q: getattr(spec.units, q, None) or "" for q in mapped}
    for quantity, column in read.items():
        declared, unit = _declared(column.unit), units[quantity]
        if (
            declared is not None
            and declared != unit
            and declared in FACTORS[QUANTITIES[quantity][1]]
        ):
            raise LogError(
                f"{path}: {word} {mapped[quantity]!r}: the file gives its unit as "
                f"{column.unit!r}, the campaign {unit!r} (units.{quantity})"
            )
    shared = None
    if "time" in read:
        _finite(table, read["time"], mapped["time"])
        shared = read["time"].values * FACTORS["time"][units["time"]]
        _check_time(table, shared, mapped["time"], spec.max_gap_s)
    stamps: dict[str, np.ndarray] = {}
    si: dict[str, np.ndarray] = {}
    for quantity, column in read.items():
        if quantity == "time":
            continue
        name = mapped[quantity]
        if column.time_s is not None and shared is None:
            times = column.time_s
            _check_time(table, times, name, spec.max_gap_s)
        elif shared is None:
            raise LogError(
                f"{path}: {word} {name!r} has no time stamps of its own (no waveform "
                "timing); name the time channel in columns.time"
            )
        elif column.values.size != shared.size:
            raise LogError(
                f"{path}: {word} {name!r} has {column.values.size} samples, the time "
                f"{word} {mapped['time']!r} {shared.size}"
            )
        else:
            times = shared
        _finite_at(table, column, name, times)
        kind = QUANTITIES[quantity][1]
        values = column.values * FACTORS[kind][units[quantity]]
        if kind == "angle" and np.max(np.abs(values)) > math.pi:
            i = int(np.argmax(np.abs(values)))
            raise LogError(
                f"{table.where(i)}: {word} {name!r}: {column.values[i]:g} {units[quantity]} at "
                f"t = {times[i]:g} s is more than half a turn: is units.{quantity} right?"
            )
        if quantity in _CLIPPED_WHEN_FLAT:
            _not_clipped(table, name, column.values, times, units[quantity], spec.flat_top_samples)
        stamps[quantity], si[quantity] = times, values
    start = max(float(times[0]) for times in stamps.values())
    end = min(float(times[-1]) for times in stamps.values())
    samples = math.floor((end - start) * rate_Hz + 1e-9) + 1  # on the grid, as simulated runs
    if samples < 2:
        raise LogError(
            f"{path}: its channels share {max(end - start, 0.0):g} s of record (from "
            f"{start:g} to {end:g} s); expected at least one control period"
        )
    t = np.arange(samples) / rate_Hz
    columns: dict[str, np.ndarray] = {name: np.full(t.size, np.nan) for name in SIGNAL_NAMES}
    flight = {name: np.full(t.size, np.nan) for name in FLIGHT_NAMES}
    columns["time_s"] = t
    for quantity, values in si.items():
        target = columns if QUANTITIES[quantity][0] in columns else flight
        target[QUANTITIES[quantity][0]] = np.interp(t + start, stamps[quantity], values)
    warnings = _plausibility(path, si, stamps, mapped, rig)
    return MeasuredLog(path, pd.DataFrame(columns), flight, mapped, start, warnings)
