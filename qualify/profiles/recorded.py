"""Recorded flight profiles: the files test engineers have, read, checked and resampled.

A recorded profile reads the actuator command and, when the file has them,
the flight conditions (Mach number or true air speed, altitude, angle of
attack) and any extra channels from a CSV, Parquet, NI TDMS or ASAM MDF4
file (:mod:`qualify.profiles.readers`). ``columns`` says which column (or
channel) holds which quantity and ``units`` the unit of each; without
``columns`` the fixed names of the default mapping are recognised:

    time_s | time_ms                      required, strictly increasing
    theta_cmd_deg | theta_cmd_rad         required, the actuator command
    mach | airspeed_m_s                   optional flight speed (one of them)
    altitude_m                            optional
    alpha_deg | alpha_rad                 optional angle of attack

(a column named like one of these with another unit, ``theta_cmd_mrad``,
``alpha``, is an error; other columns are ignored). Every value is converted
to SI as it is read. Quantities the file does not give come from the
profile's ``flight`` constants, else the defaults (Mach 0.8, 3000 m, 0 deg).

Resampling: every channel through a not-a-knot cubic spline (C2) through its
samples at their own time stamps (jittered or not), so the command's rate
and acceleration are the spline's analytic derivatives and a load computed
from the flight channels has a continuous second derivative (a C1
interpolant such as PCHIP would make d2T_r jump at every sample); extra
channels, which feed nothing, are interpolated linearly. Time is shifted so
the command's first sample is t = 0; outside the record the first and last
values are held.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import (
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from qualify.fields import Finite, Positive, StrictModel, only_one_in_json
from qualify.profiles.base import Command, FlightConditions
from qualify.profiles.readers import (
    FORMAT_NAMES,
    SUFFIXES,
    Column,
    Format,
    ProfileError,
    Table,
    format_of,
    read_table,
)
from qualify.profiles.synthetic import (
    DEFAULT_ALPHA_DEG,
    DEFAULT_ALTITUDE_M,
    ONE_SPEED,
    ConstantFlight,
)
from qualify.units import RAD_PER_DEG
from qualify.validation import did_you_mean

if TYPE_CHECKING:  # scipy is imported when a file is read: validating a campaign needs none
    from scipy.interpolate import CubicSpline

__all__ = ["ProfileError", "RecordedProfile"]

FEET = 0.3048  # m
KNOT = 1852.0 / 3600.0  # m/s
# quantity -> unit -> factor to SI
FACTORS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "command": {"deg": RAD_PER_DEG, "rad": 1.0},
    "alpha": {"deg": RAD_PER_DEG, "rad": 1.0},
    "altitude": {"m": 1.0, "ft": FEET},
    "airspeed": {"m/s": 1.0, "kt": KNOT},
    "mach": {"": 1.0},
}
SI_UNITS = {"time": "s", "command": "rad", "alpha": "rad", "altitude": "m", "airspeed": "m/s"}
FLIGHT_QUANTITIES = ("mach", "airspeed", "altitude", "alpha")
# physically possible values in SI (a fin deflects less than half a turn, alpha within
# +-90 deg): a sample outside is a corrupt or misread file, not a flight
_PLAUSIBLE = {
    "command": (-np.pi, np.pi),
    "alpha": (-np.pi / 2, np.pi / 2),
    "mach": (0.0, 30.0),
    "airspeed": (0.0, 1e4),
    "altitude": (-1e3, 1e5),
}
# the default mapping: a column name's prefix and its units (the names this loader always read)
_DEFAULT_NAMES = {
    "time": ("time", {"s": "s", "ms": "ms"}),
    "command": ("theta_cmd", {"deg": "deg", "rad": "rad"}),
    "alpha": ("alpha", {"deg": "deg", "rad": "rad"}),
    "altitude": ("altitude", {"m": "m"}),
    "airspeed": ("airspeed", {"m_s": "m/s"}),
}
# how files spell units (TDMS unit_string, MDF4 channel units), for the check against `units`
_SPELLINGS = {
    "s": {"s", "sec", "second", "seconds"},
    "ms": {"ms", "msec"},
    "us": {"us", "µs", "μs", "usec"},
    "deg": {"deg", "°", "degree", "degrees"},
    "rad": {"rad", "radian", "radians"},
    "m": {"m", "meter", "metre", "meters", "metres"},
    "ft": {"ft", "feet", "foot"},
    "m/s": {"m/s", "m s^-1", "m*s^-1", "mps", "m_s"},
    "kt": {"kt", "kts", "kn", "knot", "knots"},
}
# a column name that ends in one of these says its unit (checked against `units`)
_NAME_SUFFIXES = {
    "_us": "us",
    "_ms": "ms",
    "_m_s": "m/s",
    "_mps": "m/s",
    "_s": "s",
    "_deg": "deg",
    "_rad": "rad",
    "_ft": "ft",
    "_m": "m",
    "_kt": "kt",
    "_kts": "kt",
}
ColumnName = Annotated[str, Field(min_length=1, max_length=256)]
ExtraName = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]{0,47}$")]
OneCharacter = Annotated[str, Field(min_length=1, max_length=1)]


class ProfileColumns(StrictModel):
    """Which column (CSV, Parquet) or channel (TDMS, MDF4) of the file holds each quantity.

    Only the quantities named are read; the others come from the profile's
    `flight` constants. A name the file does not have is an error that lists
    the file's columns.
    """

    model_config = ConfigDict(  # as `_one_speed` checks
        json_schema_extra=only_one_in_json("mach", "airspeed", {"type": "string"})
    )

    time: ColumnName | None = Field(
        None,
        description="Time stamps, strictly increasing. Required for CSV and Parquet; for TDMS "
        "a time channel, or none when the channels carry waveform timing (wf_increment); "
        "none for MDF4 (each channel's own time stamps, its group's master channel).",
    )
    command: ColumnName = Field(description="The actuator command angle.")
    mach: ColumnName | None = Field(None, description="Mach number (no unit).")
    airspeed: ColumnName | None = Field(
        None, description="True air speed; give mach or airspeed, not both."
    )
    altitude: ColumnName | None = Field(None, description="Geopotential altitude.")
    alpha: ColumnName | None = Field(None, description="Angle of attack of the vehicle.")
    extra: dict[ExtraName, ColumnName] = Field(
        default_factory=dict,
        description="Further channels to keep, name -> column: stored as they are in the "
        "file (no unit conversion: end the name with its unit, e.g. `hinge_moment_Nm`), "
        "interpolated linearly, written to the run's profile.parquet and recording.",
    )

    @model_validator(mode="after")
    def _one_speed(self) -> ProfileColumns:
        if self.mach is not None and self.airspeed is not None:
            raise ValueError("give only one of mach and airspeed")
        return self

    def mapped(self) -> dict[str, str]:
        """Quantity -> column, for the quantities named."""
        names = {q: getattr(self, q) for q in ("time", "command", *FLIGHT_QUANTITIES)}
        return {q: name for q, name in names.items() if name is not None}


class ProfileUnits(StrictModel):
    """The unit of each mapped column; every mapped quantity with a unit needs one.

    A column whose name ends in a unit (`t_s`, `fin_cmd_deg`, `altitude_ft`)
    must be given that unit, and a TDMS or MDF4 channel that declares a unit
    the same one: a mismatch is an error, not a guess.
    """

    time: Literal["s", "ms", "us"] | None = Field(None, description="s, ms or us.")
    command: Literal["deg", "rad"] | None = Field(None, description="deg or rad.")
    airspeed: Literal["m/s", "kt"] | None = Field(None, description="m/s or kt.")
    altitude: Literal["m", "ft"] | None = Field(None, description="m or ft.")
    alpha: Literal["deg", "rad"] | None = Field(None, description="deg or rad.")


class CsvOptions(StrictModel):
    """How a CSV file is written: separators, comment lines, lines around the header."""

    delimiter: OneCharacter = Field(",", description="Field separator, e.g. `;` or a tab.")
    decimal: Literal[".", ","] = Field(".", description="Decimal separator of the numbers.")
    comment: OneCharacter | None = Field(
        "#", description="Lines starting with it (after spaces) are skipped; none: no comments."
    )
    skip_lines: Annotated[int, Field(ge=0, le=10_000)] = Field(
        0, description="Lines before the header row to skip (a logger's preamble)."
    )
    units_row: bool = Field(
        False,
        description="The row after the header gives units: skipped (the units are `units:`).",
    )

    @field_validator("delimiter", "comment")
    @classmethod
    def _not_a_line_break_or_quote(cls, value: str | None) -> str | None:
        if value is not None and (value in '\r\n"' or value.isalnum() or value == "."):
            raise ValueError(
                f"expected a punctuation character or a tab (not a letter, digit, '.', quote "
                f"or line break), got {value!r}"
            )
        return value

    @model_validator(mode="after")
    def _separators_differ(self) -> CsvOptions:
        if self.delimiter == self.decimal:
            raise ValueError(f"delimiter and decimal are both {self.delimiter!r}")
        if self.comment is not None and self.comment in (self.delimiter, self.decimal):
            raise ValueError(f"comment {self.comment!r} is also a separator")
        return self


class TdmsOptions(StrictModel):
    """Which group of a TDMS file holds the channels."""

    group: str | None = Field(None, description="Channel group; default: the file's only one.")


class RecordedFlight(StrictModel):
    """Constant flight conditions for the quantities the file does not give (each default
    only when neither the file nor this gives it: Mach 0.8, 3000 m, 0 deg)."""

    model_config = ConfigDict(json_schema_extra=ONE_SPEED)  # as `_one_speed` checks

    mach: Positive | None = Field(None, description="Mach number.")
    airspeed_m_s: Positive | None = Field(None, description="True air speed [m/s].")
    altitude_m: Annotated[float, Field(ge=-500.0, le=32_000.0)] | None = Field(
        None, description="Geopotential altitude [m], ISA 1976 valid to 32 km."
    )
    alpha_deg: Finite | None = Field(None, description="Angle of attack [deg].")

    @model_validator(mode="after")
    def _one_speed(self) -> RecordedFlight:
        if self.mach is not None and self.airspeed_m_s is not None:
            raise ValueError("give only one of mach and airspeed_m_s")
        return self

    def constant(self) -> ConstantFlight:
        """These constants, the defaults where not given."""
        return ConstantFlight(**{k: v for k, v in self.model_dump().items() if v is not None})


@dataclass(frozen=True)
class _Channel:
    column: str  # as the file names it
    unit: str  # as given or read from the name ("" for Mach and extra channels)
    spline: CubicSpline | None  # None for an extra channel (interpolated linearly)
    time_s: np.ndarray
    values: np.ndarray  # SI


@dataclass(frozen=True)
class _Record:
    duration_s: float
    command: _Channel
    channels: dict[str, _Channel]  # flight quantities the file gives
    extra: dict[str, _Channel]


def _name_unit(column: str) -> str | None:
    return next((unit for end, unit in _NAME_SUFFIXES.items() if column.endswith(end)), None)


def _spelled(unit: str | None) -> str | None:
    """Our spelling of a unit a file declares (None when it is none of ours)."""
    if not unit:
        return None
    text = unit.strip().strip("[]()").strip().lower()
    return next((ours for ours, spellings in _SPELLINGS.items() if text in spellings), None)


def _default_mapping(table: Table) -> dict[str, tuple[str, str]]:
    """Quantity -> (column, unit) from the fixed names; known channels with unknown units fail."""
    found: dict[str, tuple[str, str]] = {}
    path = table.path
    for column in table.names:
        name = column.strip()
        if name == "mach":
            found["mach"] = (column, "")
            continue
        for quantity, (prefix, units) in _DEFAULT_NAMES.items():
            if name != prefix and not name.startswith(prefix + "_"):
                continue
            unit = name[len(prefix) + 1 :]
            if unit not in units:
                expected = " or ".join(f"{prefix}_{u}" for u in units)
                raise ProfileError(
                    f"{path}: column {name!r}: unknown unit {unit or '(none)'!r}, "
                    f"expected {expected}"
                )
            if quantity in found:
                raise ProfileError(
                    f"{path}: columns {found[quantity][0]!r} and {name!r} both give {prefix}"
                )
            found[quantity] = (column, units[unit])
    for quantity in ("time", "command"):
        if quantity not in found and not (quantity == "time" and table.own_time):
            prefix, units = _DEFAULT_NAMES[quantity]
            expected = " or ".join(f"{prefix}_{u}" for u in units)
            raise ProfileError(
                f"{path}: missing column {expected} (its columns: {_listed(table.names)}); "
                "name the file's own columns in `columns:` and their units in `units:`"
            )
    if "mach" in found and "airspeed" in found:
        raise ProfileError(f"{path}: give only one of the columns mach and airspeed_m_s")
    return found


def _listed(names: list[str], most: int = 20) -> str:
    shown = ", ".join(repr(n) for n in names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "") or "none"


def _word(table: Table) -> str:
    return "channel" if table.kind in ("tdms", "mdf4") else "column"


def _column(table: Table, field: str, name: str) -> Column:
    if name not in table.columns:
        word = _word(table)
        raise ProfileError(
            f"{table.path}: {field}: no {word} {name!r} in the file"
            f"{did_you_mean(name, table.names)}; "
            f"its {word}s: {_listed(table.names)}"
        )
    return table.columns[name]()


def _finite(table: Table, column: Column, name: str) -> None:
    bad = np.flatnonzero(~np.isfinite(column.values))
    if bad.size:
        i = bad[0]
        raise ProfileError(
            f"{table.where(i)}: {_word(table)} {name!r}: expected a finite number, "
            f"got {column.text(i)}"
        )


def _check_time(table: Table, t: np.ndarray, name: str, max_gap_s: float | None) -> None:
    """Strictly increasing, at least 4 samples, no gap above the limit; messages at the row."""
    place = table.where
    if t.size < 4:
        raise ProfileError(f"{table.path}: {name}: expected at least 4 samples, got {t.size}")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = bad[0] + 1
        why = "a repeated time stamp" if steps[bad[0]] == 0 else "time goes back"
        raise ProfileError(
            f"{place(i)}: time must increase strictly, got {t[i]:g} s after "
            f"{t[i - 1]:g} s ({why} in {_word(table)} {name!r})"
        )
    limit = max_gap_s if max_gap_s is not None else 5.0 * float(np.median(steps))
    gaps = np.flatnonzero(steps > limit)
    if gaps.size:
        i = gaps[0] + 1
        raise ProfileError(
            f"{place(i)}: gap of {steps[gaps[0]]:g} s in the time of {_word(table)} {name!r} "
            f"(more than {limit:g} s: max_gap_s)"
        )


def _plausible(
    table: Table, quantity: str, column: Column, name: str, unit: str, times: np.ndarray
) -> None:
    if quantity not in _PLAUSIBLE:
        return
    low, high = (bound / FACTORS[quantity][unit] for bound in _PLAUSIBLE[quantity])
    data = column.values
    outside = np.flatnonzero((data < low) | (data > high))
    if outside.size:
        i = outside[0]
        raise ProfileError(
            f"{table.where(i)}: {_word(table)} {name!r}: {data[i]:g} is outside "
            f"[{low:g}, {high:g}]{' ' + unit if unit else ''} at t = {times[i]:g} s, "
            "what a flight record can hold"
        )


def _read(profile: RecordedProfile) -> _Record:
    path = profile.file
    kind = format_of(path, profile.format)
    if kind is None:  # the schema refuses it; a profile built in Python may not have
        raise ProfileError(f"{path}: cannot tell the format from its suffix; give `format:`")
    group = profile.tdms.group if profile.tdms is not None else None
    table = read_table(path, kind, profile.csv, group)
    try:
        return _record(profile, table)
    finally:
        table.close()


def _record(profile: RecordedProfile, table: Table) -> _Record:
    path = table.path
    if profile.columns is None:
        mapping = _default_mapping(table)
        extra: dict[str, str] = {}
        fields = {q: f"column {c!r}" for q, (c, _) in mapping.items()}
    else:
        units = profile.units or ProfileUnits()
        mapping = {
            q: (name, getattr(units, q, None) or "") for q, name in profile.columns.mapped().items()
        }
        extra = profile.columns.extra
        fields = {q: f"columns.{q}" for q in mapping}
    _no_constant_for_a_column(profile, mapping)
    read = {q: (name, unit, _column(table, fields[q], name)) for q, (name, unit) in mapping.items()}
    extras = {e: (name, _column(table, f"columns.extra.{e}", name)) for e, name in extra.items()}
    for quantity, (name, unit, column) in read.items():
        declared = _spelled(column.unit)
        if declared is not None and unit and declared != unit and declared in FACTORS[quantity]:
            raise ProfileError(
                f"{path}: {_word(table)} {name!r}: the file gives its unit as "
                f"{column.unit!r}, the campaign {unit!r} (units.{quantity})"
            )

    shared = None  # the table's time column [s]
    if "time" in read:
        name, unit, column = read["time"]
        _finite(table, column, name)
        shared = column.values * FACTORS["time"][unit]
        _check_time(table, shared, name, profile.max_gap_s)

    def timed(name: str, column: Column) -> np.ndarray:
        """The column's time stamps [s]: its own, else the time column's."""
        word = _word(table)
        if column.time_s is not None and shared is None:
            _check_time(table, column.time_s, name, profile.max_gap_s)
            return column.time_s
        if shared is None:
            raise ProfileError(
                f"{path}: {word} {name!r} has no time stamps of its own (no waveform timing); "
                "name the time channel in columns.time"
            )
        if column.values.size != shared.size:
            raise ProfileError(
                f"{path}: {word} {name!r} has {column.values.size} samples, the time "
                f"{word} {read['time'][0]!r} {shared.size}"
            )
        return shared

    channels: dict[str, _Channel] = {}
    for quantity, (name, unit, column) in read.items():
        if quantity == "time":
            continue
        times = timed(name, column)
        _finite(table, column, name)
        _plausible(table, quantity, column, name, unit, times)
        channels[quantity] = _Channel(
            name, unit, None, times, column.values * FACTORS[quantity][unit]
        )
    start = channels["command"].time_s[0]
    end = channels["command"].time_s[-1]
    kept: dict[str, _Channel] = {}
    for e, (name, column) in extras.items():
        times = timed(name, column)
        _finite(table, column, name)
        kept[e] = _Channel(name, "", None, times - start, column.values)
    from scipy.interpolate import CubicSpline

    splined: dict[str, _Channel] = {}
    for quantity, channel in channels.items():
        t = channel.time_s - start
        if quantity != "command" and channel.time_s is not shared:
            _covers(table, channel, start, end, profile.max_gap_s)
        splined[quantity] = _Channel(
            channel.column, channel.unit, CubicSpline(t, channel.values), t, channel.values
        )
    command = splined.pop("command")
    return _Record(duration_s=float(end - start), command=command, channels=splined, extra=kept)


def _covers(table: Table, channel: _Channel, start: float, end: float, max_gap: float | None):
    """A channel with its own time stamps spans the command's record (within one gap)."""
    t = channel.time_s
    limit = max_gap if max_gap is not None else 5.0 * float(np.median(np.diff(t)))
    if t[0] > start + limit or t[-1] < end - limit:
        raise ProfileError(
            f"{table.path}: {_word(table)} {channel.column!r} covers {t[0]:g} to {t[-1]:g} s, "
            f"the command {start:g} to {end:g} s; expected it to span the command's record"
        )


def _no_constant_for_a_column(profile: RecordedProfile, mapping: dict[str, Any]) -> None:
    """A flight constant for a quantity the file gives would be silently ignored: refuse it."""
    flight = profile.flight
    speeds = [q for q in ("mach", "airspeed") if q in mapping]
    given = {
        "mach": speeds,
        "airspeed_m_s": speeds,
        "altitude_m": ["altitude"] if "altitude" in mapping else [],
        "alpha_deg": ["alpha"] if "alpha" in mapping else [],
    }
    for field, quantities in given.items():
        if getattr(flight, field) is not None and quantities:
            column = mapping[quantities[0]][0]
            raise ProfileError(
                f"{profile.file}: flight.{field}: the file gives {quantities[0]} "
                f"(column {column!r}); remove flight.{field}, which would be ignored"
            )


class RecordedProfile(StrictModel):
    """A profile recorded in a file: CSV, Parquet, NI TDMS or ASAM MDF4.

    `columns` names the file's column (or channel) of each quantity and
    `units` their units (time s / ms / us, angles deg / rad, altitude m / ft,
    air speed m/s / kt); values are converted to SI as they are read. Without
    `columns`, the fixed names are read: `time_s` or `time_ms`,
    `theta_cmd_deg` or `theta_cmd_rad` (required), `mach` or `airspeed_m_s`,
    `altitude_m`, `alpha_deg` or `alpha_rad`. Quantities the file does not
    give come from `flight` (else Mach 0.8, 3000 m, 0 deg); giving both is an
    error. Every channel is resampled onto the control grid through a
    not-a-knot cubic spline through its samples at their own time stamps
    (jittered stamps are fine; extra channels linearly); time starts at the
    command's first sample; the end values are held after it.

    Errors name the file and the row (CSV: the line) or time: a mapped column
    the file lacks (with the file's columns and a "did you mean"), a unit that
    contradicts the column's name or the unit a TDMS / MDF4 channel declares,
    a cell that is not a finite number, time stamps that repeat or go back, a
    gap above `max_gap_s`, fewer than 4 samples, a value outside what a flight
    record can hold after conversion (command within +-180 deg, alpha +-90
    deg, Mach 0 to 30, air speed 0 to 10 km/s, altitude -1 to 100 km), a
    channel with its own time stamps that does not span the command's record.
    docs/profiles_and_loads.md has the details and a worked example.
    """

    type: Literal["recorded"] = Field(
        "recorded", description="`recorded`: selects this profile kind."
    )
    file: Path = Field(
        description="The file; a relative path is relative to the campaign file. Its format "
        "from the suffix: .csv .txt .tsv (CSV), .parquet .pq, .tdms, .mf4 .mdf (MDF4)."
    )
    format: Format | None = Field(
        None, description="csv, parquet, tdms or mdf4; default: from the file's suffix."
    )
    columns: ProfileColumns | None = Field(
        None, description="Which column holds each quantity; default: the fixed names."
    )
    units: ProfileUnits | None = Field(None, description="The unit of each mapped column.")
    csv: CsvOptions | None = Field(
        None, description="CSV separators, comments, header lines; default: `,` `.` `#`."
    )
    tdms: TdmsOptions | None = Field(None, description="TDMS channel group.")
    flight: RecordedFlight = Field(
        default_factory=RecordedFlight, description="Flight conditions the file does not give."
    )
    max_gap_s: float | None = Field(
        None, gt=0.0, description="Largest allowed time step [s]; default 5x the median step."
    )
    _record: _Record | None = PrivateAttr(None)

    @field_validator("format")
    @classmethod
    def _known_format(cls, value: Format | None, info: ValidationInfo) -> Format | None:
        file = info.data.get("file")
        if value is None and file is not None and format_of(file, None) is None:
            suffixes = " ".join(SUFFIXES)
            raise ValueError(
                f"cannot tell the format of {Path(file).name!r} from its suffix ({suffixes}); "
                "give format: csv, parquet, tdms or mdf4"
            )
        return value

    @field_validator("columns")
    @classmethod
    def _time_column(
        cls, value: ProfileColumns | None, info: ValidationInfo
    ) -> ProfileColumns | None:
        kind = _kind(info)
        if value is None or kind is None:
            return value
        if value.time is None and kind in ("csv", "parquet"):
            raise ValueError(f"time: required for a {FORMAT_NAMES[kind]} file")
        if value.time is not None and kind == "mdf4":
            raise ValueError(
                "time: an MDF4 channel carries its own time stamps (its group's master "
                "channel); leave columns.time out"
            )
        return value

    @field_validator("units")
    @classmethod
    def _units_of_the_columns(
        cls, value: ProfileUnits | None, info: ValidationInfo
    ) -> ProfileUnits | None:
        if "columns" not in info.data:  # the columns are invalid: reported already
            return value
        columns = info.data["columns"]
        if columns is None:
            if value is not None:
                raise ValueError("units go with columns (the default names carry their units)")
            return value
        value = value or ProfileUnits()
        mapped = columns.mapped()
        for quantity in ProfileUnits.model_fields:
            unit = getattr(value, quantity)
            column = mapped.get(quantity)
            if column is None:
                if unit is not None:
                    raise ValueError(f"{quantity}: no column is mapped to {quantity}")
                continue
            allowed = " or ".join(FACTORS[quantity])
            if unit is None:
                raise ValueError(f"{quantity}: required: the unit of column {column!r} ({allowed})")
            named = _name_unit(column)
            if named is not None and named in FACTORS[quantity] and named != unit:
                raise ValueError(
                    f"{quantity}: {unit}, but column {column!r} is named in {named}; "
                    "correct one of them"
                )
        return value

    @field_validator("csv")
    @classmethod
    def _csv_for_a_csv(cls, value: CsvOptions | None, info: ValidationInfo) -> CsvOptions | None:
        kind = _kind(info)
        if value is not None and kind not in (None, "csv"):
            raise ValueError(f"CSV options, but the file is {FORMAT_NAMES[kind]}")
        return value

    @field_validator("tdms")
    @classmethod
    def _tdms_for_a_tdms(
        cls, value: TdmsOptions | None, info: ValidationInfo
    ) -> TdmsOptions | None:
        kind = _kind(info)
        if value is not None and kind not in (None, "tdms"):
            raise ValueError(f"TDMS options, but the file is {FORMAT_NAMES[kind]}")
        return value

    def load(self) -> RecordedProfile:
        """Read and check the file now (raises :class:`ProfileError`); returns self."""
        if self._record is None:
            self._record = _read(self)
        return self

    @property
    def duration_s(self) -> float:
        """Length of the record [s]."""
        return self.load()._record.duration_s

    def command(self, t: np.ndarray) -> Command:
        """Resampled command and its spline derivatives (SI), held outside the record."""
        record = self.load()._record
        spline = record.command.spline
        inside = (t >= 0.0) & (t <= record.duration_s)
        tc = np.clip(t, 0.0, record.duration_s)
        angle = spline(tc)
        rate = np.where(inside, spline(tc, 1), 0.0)
        accel = np.where(inside, spline(tc, 2), 0.0)
        return angle, rate, accel

    def conditions(self, t: np.ndarray) -> FlightConditions:
        """Recorded flight channels, the ``flight`` constants (or defaults) for the others."""
        record = self.load()._record
        defaults = self.flight.constant().at(t)
        tc = np.clip(t, 0.0, record.duration_s)

        def channel(name: str, default: np.ndarray | None) -> np.ndarray | None:
            return record.channels[name].spline(tc) if name in record.channels else default

        has_speed = "mach" in record.channels or "airspeed" in record.channels
        return FlightConditions(
            altitude_m=channel("altitude", defaults.altitude_m),
            alpha_rad=channel("alpha", defaults.alpha_rad),
            mach=channel("mach", None if has_speed else defaults.mach),
            airspeed_m_s=channel("airspeed", None if has_speed else defaults.airspeed_m_s),
        )

    def extra(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """The extra channels at times t (linear interpolation, end values held)."""
        record = self.load()._record
        return {name: np.interp(t, c.time_s, c.values) for name, c in record.extra.items()}

    def file_channels(self) -> dict[str, tuple[str, str]]:
        """Flight quantity -> (column, unit as given) for those the file gives."""
        record = self.load()._record
        return {q: (c.column, c.unit) for q, c in record.channels.items()}

    def sources(self) -> dict[str, dict[str, Any]]:
        """Where each flight condition comes from: a file column or a constant (for spec.json).

        Keys ``mach``, ``airspeed_m_s``, ``altitude_m``, ``alpha_rad``.
        """
        given = self.file_channels()
        file = str(self.file)

        def from_file(quantity: str) -> dict[str, Any]:
            column, unit = given[quantity]
            entry = {"source": "file", "file": file, "column": column}
            return {**entry, "unit": unit} if unit else entry

        def constant(field: str, default: float, **more: str) -> dict[str, Any]:
            value = getattr(self.flight, field)
            source = "constant" if value is not None else "default"
            return {
                "source": source,
                "value": default if value is None else value,
                "field": f"profile.flight.{field}",
                **more,
            }

        sources: dict[str, dict[str, Any]] = {}
        speed = next((q for q in ("mach", "airspeed") if q in given), None)
        computed_mach = {"source": "computed", "from": "air speed / ISA speed of sound"}
        computed_speed = {"source": "computed", "from": "Mach x ISA speed of sound"}
        if speed == "mach":
            sources["mach"], sources["airspeed_m_s"] = from_file("mach"), computed_speed
        elif speed == "airspeed":
            sources["mach"], sources["airspeed_m_s"] = computed_mach, from_file("airspeed")
        elif self.flight.airspeed_m_s is not None:
            sources["mach"] = computed_mach
            sources["airspeed_m_s"] = constant("airspeed_m_s", self.flight.airspeed_m_s)
        else:
            sources["mach"] = constant("mach", self.flight.constant().mach)
            sources["airspeed_m_s"] = computed_speed
        sources["altitude_m"] = (
            from_file("altitude")
            if "altitude" in given
            else constant("altitude_m", DEFAULT_ALTITUDE_M)
        )
        sources["alpha_rad"] = (
            from_file("alpha")
            if "alpha" in given
            else constant("alpha_deg", DEFAULT_ALPHA_DEG, unit="deg")
        )
        return sources


def _kind(info: ValidationInfo) -> Format | None:
    """The file's format, from the fields validated so far (None when they failed)."""
    file = info.data.get("file")
    if file is None or "format" not in info.data:
        return None
    return format_of(file, info.data["format"])
