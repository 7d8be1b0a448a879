"""Recorded flight profiles read from CSV, resampled onto any time grid.

File format: a header row, then one row per sample. Column names carry their
units; the recognised ones are

    time_s | time_ms                      required, strictly increasing
    theta_cmd_deg | theta_cmd_rad         required, the actuator command
    mach | airspeed_m_s                   optional flight speed (one of them)
    altitude_m                            optional
    alpha_deg | alpha_rad                 optional angle of attack

Other columns are ignored, except that a column named like a recognised
channel with another unit (``theta_cmd_mrad``, ``alpha``) is an error.
Channels a file lacks come from the profile's ``flight`` defaults.

Resampling: every channel through a not-a-knot cubic spline (C2), so the
command's rate and acceleration are the spline's analytic derivatives and a
load computed from the flight channels has a continuous second derivative
(a C1 interpolant such as PCHIP would make d2T_r jump at every sample).
Time is shifted so the first sample is t = 0; outside the record the first
and last values are held.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import pandas as pd
from pydantic import Field, PrivateAttr

from qualify.errors import QualifyError
from qualify.fields import StrictModel
from qualify.io.tables import cell_text, read_csv_table
from qualify.profiles.base import Command, FlightConditions
from qualify.profiles.synthetic import ConstantFlight
from qualify.units import RAD_PER_DEG

if TYPE_CHECKING:  # scipy is imported when a file is read: validating a campaign needs none
    from scipy.interpolate import CubicSpline

_UNITS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "theta_cmd": {"deg": RAD_PER_DEG, "rad": 1.0},
    "alpha": {"deg": RAD_PER_DEG, "rad": 1.0},
    "altitude": {"m": 1.0},
    "airspeed": {"m_s": 1.0},
}
_REQUIRED = ("time", "theta_cmd")
# physically possible values in SI (a fin deflects less than half a turn, alpha within
# +-90 deg): a cell outside is a corrupt or misread file, not a flight
_PLAUSIBLE = {
    "theta_cmd": (-np.pi, np.pi),
    "alpha": (-np.pi / 2, np.pi / 2),
    "mach": (0.0, 30.0),
    "airspeed": (0.0, 1e4),
    "altitude": (-1e3, 1e5),
}


class ProfileError(QualifyError):
    """A recorded profile file is missing or malformed."""


@dataclass(frozen=True)
class _Record:
    duration_s: float
    command: CubicSpline
    channels: dict[str, CubicSpline]


def _channel_columns(frame: pd.DataFrame, path: Path) -> dict[str, tuple[str, float]]:
    """Map channel -> (column, SI factor); reject known channels with unknown units."""
    found: dict[str, tuple[str, float]] = {}
    for column in frame.columns:
        name = str(column).strip()
        if name == "mach":
            found["mach"] = (column, 1.0)
            continue
        for channel, units in _UNITS.items():
            if name != channel and not name.startswith(channel + "_"):
                continue
            unit = name[len(channel) + 1 :]
            if unit not in units:
                expected = " or ".join(f"{channel}_{u}" for u in units)
                raise ProfileError(
                    f"{path}: column {name!r}: unknown unit {unit or '(none)'!r}, "
                    f"expected {expected}"
                )
            if channel in found:
                raise ProfileError(
                    f"{path}: columns {found[channel][0]!r} and {name!r} both give {channel}"
                )
            found[channel] = (column, units[unit])
    for channel in _REQUIRED:
        if channel not in found:
            expected = " or ".join(f"{channel}_{u}" for u in _UNITS[channel])
            raise ProfileError(f"{path}: missing column {expected}")
    if "mach" in found and "airspeed" in found:
        raise ProfileError(f"{path}: give only one of the columns mach and airspeed_m_s")
    return found


def _read(path: Path, max_gap_s: float | None) -> _Record:
    frame = read_csv_table(path, "profile file", ProfileError)
    columns = _channel_columns(frame, path)
    values: dict[str, np.ndarray] = {}
    for channel, (column, factor) in columns.items():
        data = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(data))
        if bad.size:
            line = bad[0] + 2  # header is line 1
            raw = cell_text(frame[column].iloc[bad[0]])
            raise ProfileError(
                f"{path}:{line}: column {column!r}: expected a finite number, got {raw}"
            )
        if channel in _PLAUSIBLE:
            low, high = (bound / factor for bound in _PLAUSIBLE[channel])
            outside = np.flatnonzero((data < low) | (data > high))
            if outside.size:
                raise ProfileError(
                    f"{path}:{outside[0] + 2}: column {column!r}: {data[outside[0]]:g} is "
                    f"outside [{low:g}, {high:g}], what a flight record can hold"
                )
        values[channel] = data * factor
    t = values["time"]
    if t.size < 4:
        raise ProfileError(f"{path}: expected at least 4 samples, got {t.size}")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        line = bad[0] + 3
        raise ProfileError(
            f"{path}:{line}: time must increase strictly, "
            f"got {t[bad[0] + 1]:g} s after {t[bad[0]]:g} s"
        )
    limit = max_gap_s if max_gap_s is not None else 5.0 * float(np.median(steps))
    gaps = np.flatnonzero(steps > limit)
    if gaps.size:
        line = gaps[0] + 3
        raise ProfileError(
            f"{path}:{line}: gap of {steps[gaps[0]]:g} s in the time column (more than {limit:g} s)"
        )
    from scipy.interpolate import CubicSpline

    t = t - t[0]
    channels = {c: CubicSpline(t, v) for c, v in values.items() if c not in _REQUIRED}
    return _Record(
        duration_s=float(t[-1]), command=CubicSpline(t, values["theta_cmd"]), channels=channels
    )


class RecordedProfile(StrictModel):
    """A profile recorded in a CSV file (see the module docstring for the format)."""

    type: Literal["recorded"] = "recorded"
    file: Path = Field(description="CSV file; a relative path is relative to the campaign file.")
    flight: ConstantFlight = Field(
        default_factory=ConstantFlight, description="Flight conditions the file does not give."
    )
    max_gap_s: float | None = Field(
        None, gt=0.0, description="Largest allowed time step [s]; default 5x the median step."
    )
    _record: _Record | None = PrivateAttr(None)

    def load(self) -> RecordedProfile:
        """Read and check the file now (raises :class:`ProfileError`); returns self."""
        if self._record is None:
            self._record = _read(self.file, self.max_gap_s)
        return self

    @property
    def duration_s(self) -> float:
        """Length of the record [s]."""
        return self.load()._record.duration_s

    def command(self, t: np.ndarray) -> Command:
        """Resampled command and its spline derivatives (SI), held outside the record."""
        record = self.load()._record
        inside = (t >= 0.0) & (t <= record.duration_s)
        tc = np.clip(t, 0.0, record.duration_s)
        angle = record.command(tc)
        rate = np.where(inside, record.command(tc, 1), 0.0)
        accel = np.where(inside, record.command(tc, 2), 0.0)
        return angle, rate, accel

    def conditions(self, t: np.ndarray) -> FlightConditions:
        """Recorded flight channels, the ``flight`` defaults for the others."""
        record = self.load()._record
        defaults = self.flight.at(t)
        tc = np.clip(t, 0.0, record.duration_s)

        def channel(name: str, default: np.ndarray | None) -> np.ndarray | None:
            return record.channels[name](tc) if name in record.channels else default

        has_speed = "mach" in record.channels or "airspeed" in record.channels
        return FlightConditions(
            altitude_m=channel("altitude", defaults.altitude_m),
            alpha_rad=channel("alpha", defaults.alpha_rad),
            mach=channel("mach", None if has_speed else defaults.mach),
            airspeed_m_s=channel("airspeed", None if has_speed else defaults.airspeed_m_s),
        )
