"""What a campaign says about its measured rig logs: files, column mapping, units, checks.

A campaign's ``measured`` section names groups of logs; each group is one file
or a glob (every file it matches is one run), the column (or channel) of each
quantity the rig recorded and its unit. The runs made from them are judged by
the campaign's criteria like simulated runs (:mod:`qualify.measured.log` reads
them, :mod:`qualify.measured.model` checks the rig model against them).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from qualify.fields import Positive, StrictModel
from qualify.profiles.readers import Format
from qualify.profiles.recorded import FACTORS as PROFILE_FACTORS
from qualify.profiles.recorded import CsvOptions, TdmsOptions, _name_unit

ColumnName = Annotated[str, Field(min_length=1, max_length=256)]

# quantity -> (signal column it fills, kind of unit); flight conditions fill the flight columns
QUANTITIES: dict[str, tuple[str, str]] = {
    "time": ("time_s", "time"),
    "torque_ref": ("torque_ref_Nm", "torque"),
    "torque": ("torque_meas_Nm", "torque"),
    "command": ("theta_cmd_rad", "angle"),
    "angle": ("theta_a_meas_rad", "angle"),
    "u": ("u_V", "voltage"),
    "current": ("i_q_meas_A", "current"),
    "actuator_current": ("i_a_meas_A", "current"),
    "mach": ("mach", "mach"),
    "airspeed": ("airspeed_m_s", "airspeed"),
    "altitude": ("altitude_m", "altitude"),
    "alpha": ("alpha_rad", "angle"),
}
# kind of unit -> unit -> factor to SI
FACTORS: dict[str, dict[str, float]] = {
    "time": PROFILE_FACTORS["time"],
    "angle": PROFILE_FACTORS["command"],
    "torque": {"Nm": 1.0, "kNm": 1e3},
    "voltage": {"V": 1.0, "mV": 1e-3},
    "current": {"A": 1.0, "mA": 1e-3},
    "altitude": PROFILE_FACTORS["altitude"],
    "airspeed": PROFILE_FACTORS["airspeed"],
    "mach": {"": 1.0},
}
# column-name endings that say a unit, beyond those of recorded profiles
_NAME_SUFFIXES = {"_kNm": "kNm", "_Nm": "Nm", "_mV": "mV", "_V": "V", "_mA": "mA", "_A": "A"}


def unit_in_name(column: str) -> str | None:
    """The unit a column's name ends in (``fin_deg``, ``T_Nm``), None when it says none."""
    found = next((u for end, u in _NAME_SUFFIXES.items() if column.endswith(end)), None)
    return found or _name_unit(column)


class LogColumns(StrictModel):
    """Which column (CSV, Parquet) or channel (TDMS, MDF4) of a log holds each quantity.

    Only `command` is required; a criterion whose metric needs a quantity the
    log does not give is an error naming it, never a pass.
    """

    time: ColumnName | None = Field(
        None,
        description="Time stamps, strictly increasing. Required for CSV and Parquet; for TDMS "
        "a time channel, or none with waveform timing; none for MDF4 (each channel's master).",
    )
    torque_ref: ColumnName | None = Field(None, description="Torque reference T_r.")
    torque: ColumnName | None = Field(None, description="Measured load torque (torque flange).")
    command: ColumnName = Field(description="Commanded actuator angle.")
    angle: ColumnName | None = Field(None, description="Measured actuator angle (encoder).")
    u: ColumnName | None = Field(None, description="Amplifier command (controller output).")
    current: ColumnName | None = Field(None, description="Loading motor's q-axis current.")
    actuator_current: ColumnName | None = Field(None, description="Actuator motor current.")
    mach: ColumnName | None = Field(None, description="Mach number (no unit).")
    airspeed: ColumnName | None = Field(None, description="True air speed.")
    altitude: ColumnName | None = Field(None, description="Geopotential altitude.")
    alpha: ColumnName | None = Field(None, description="Angle of attack.")

    def mapped(self) -> dict[str, str]:
        """Quantity -> column, for the quantities named."""
        names = {q: getattr(self, q) for q in QUANTITIES}
        return {q: name for q, name in names.items() if name is not None}


TimeUnit = Literal["s", "ms", "us"]
AngleUnit = Literal["deg", "rad"]
TorqueUnit = Literal["Nm", "kNm"]
CurrentUnit = Literal["A", "mA"]


class LogUnits(StrictModel):
    """The unit of each mapped column (every mapped quantity but Mach needs one)."""

    time: TimeUnit | None = Field(None, description="s, ms or us.")
    torque_ref: TorqueUnit | None = Field(None, description="Nm or kNm.")
    torque: TorqueUnit | None = Field(None, description="Nm or kNm.")
    command: AngleUnit | None = Field(None, description="deg or rad.")
    angle: AngleUnit | None = Field(None, description="deg or rad.")
    u: Literal["V", "mV"] | None = Field(None, description="V or mV.")
    current: CurrentUnit | None = Field(None, description="A or mA.")
    actuator_current: CurrentUnit | None = Field(None, description="A or mA.")
    airspeed: Literal["m/s", "kt"] | None = Field(None, description="m/s or kt.")
    altitude: Literal["m", "ft"] | None = Field(None, description="m or ft.")
    alpha: AngleUnit | None = Field(None, description="deg or rad.")


class MeasuredSpec(StrictModel):
    """Rig logs judged as runs: one file or a glob (each file it matches is a run).

    Each log is read with the recorded profiles' readers (CSV, Parquet, NI
    TDMS, ASAM MDF4), converted to SI and resampled linearly onto the
    campaign's control grid (`simulation.control_rate_Hz`) from its first
    common time stamp. A log with time stamps that repeat or go back, a gap
    above `max_gap_s`, a value that is not a number, or a measured torque or
    current that sits at its extreme for `flat_top_samples` samples (a clipped
    reading) is not judged: its run is an error naming the file, channel and
    time. Values implausible for the rig (a torque beyond twice the loading
    motor's peak, an angle 57 times its command or a 57th of it: deg declared
    as rad, or rad declared as deg) are warnings on the run.
    """

    file: str = Field(
        min_length=1,
        description="A log file or a glob (`logs/*.tdms`), relative to the campaign file; "
        "every file matched is one run (sorted by path).",
    )
    format: Format | None = Field(
        None, description="csv, parquet, tdms or mdf4; default: from each file's suffix."
    )
    columns: LogColumns = Field(description="Which column holds each quantity.")
    units: LogUnits = Field(default_factory=LogUnits, description="The unit of each column.")
    csv: CsvOptions | None = Field(None, description="CSV separators, comments, header lines.")
    tdms: TdmsOptions | None = Field(None, description="TDMS channel group.")
    max_gap_s: Positive | None = Field(
        None, description="Largest allowed time step [s]; default 5x the median step."
    )
    flat_top_samples: Annotated[int, Field(ge=3, le=1_000_000)] = Field(
        20,
        description="A measured torque or current equal to its maximum or minimum for this "
        "many consecutive samples is a clipped reading (an error).",
    )
    model_check: bool = Field(
        False,
        description="Also simulate the log's command and torque reference on the campaign's "
        "rig and report the model error (torque and position, and the frequency response "
        "of both for sine or chirp logs).",
    )
    controller: str | None = Field(
        None,
        description="The campaign's controller the rig ran (for the model check); default: "
        "the campaign's only one.",
    )

    @model_validator(mode="after")
    def _units_of_the_columns(self) -> MeasuredSpec:
        for quantity, column in self.columns.mapped().items():
            kind = QUANTITIES[quantity][1]
            unit = getattr(self.units, quantity, None)
            allowed = " or ".join(FACTORS[kind])
            if kind == "mach":
                continue
            if unit is None:
                raise ValueError(f"units.{quantity}: required: the unit of column {column!r}")
            named = unit_in_name(column)
            if named is not None and named in FACTORS[kind] and named != unit:
                raise ValueError(
                    f"units.{quantity}: {unit}, but column {column!r} is named in {named}; "
                    f"correct one of them ({allowed})"
                )
        for quantity in LogUnits.model_fields:
            if getattr(self.units, quantity) is not None and quantity not in self.columns.mapped():
                raise ValueError(f"units.{quantity}: no column is mapped to {quantity}")
        if self.model_check and self.columns.torque_ref is None:
            raise ValueError(
                "model_check: the model is driven by the log's torque reference: map "
                "columns.torque_ref"
            )
        return self
