"""A run's flight conditions over time, for its outputs (signals.parquet, recording, page).

Computed outside the time loop from the profile at the run's sample times,
by the functions the load calculator uses (:func:`mach_number`,
:func:`dynamic_pressure`, :meth:`HingeMomentLoad.hinge_coefficient`, the ISA
of :mod:`qualify.loads.atmosphere`), so they are the conditions that drove
the load, not a second model of them.

Which are stored (the others are NaN, so every run has the same columns):

- a hinge-moment load: all of them (Mach, air speed, altitude, alpha,
  dynamic pressure, C_h), from the file's columns or the profile's constants;
- otherwise (a proportional load, no load, a torque reference), nothing the
  run did not use, except the flight quantities a recorded profile's file
  gives (Mach or air speed, altitude, alpha): recorded data, shown as read.

:func:`flight_sources` says for each where it came from (spec.json).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from qualify.loads.calculators import (
    HingeMomentLoad,
    HingeTable,
    LoadCalculator,
    airspeed,
    dynamic_pressure,
    mach_number,
)
from qualify.profiles import RecordedProfile
from qualify.profiles.base import Profile
from qualify.sim.signals import FLIGHT_NAMES

# flight quantity of a recorded file -> the column it fills
_FILE_COLUMNS = {
    "mach": "mach",
    "airspeed": "airspeed_m_s",
    "altitude": "altitude_m",
    "alpha": "alpha_rad",
}


def _file_channels(profile: Profile) -> dict[str, tuple[str, str]]:
    return profile.file_channels() if isinstance(profile, RecordedProfile) else {}


def flight_series(
    profile: Profile | None,
    load: LoadCalculator | None,
    t: np.ndarray,
    measured_angle: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The flight-condition columns (:data:`FLIGHT_NAMES`) at times t, NaN where not stored.

    ``measured_angle`` is the angle a measured-angle load used (the
    actuator-side encoder reading), needed for its C_h.
    """
    series = {name: np.full(t.size, np.nan) for name in FLIGHT_NAMES}
    if profile is None:
        return series
    filed = _file_channels(profile)
    drives = isinstance(load, HingeMomentLoad)
    if not drives and not filed:
        return series
    conditions = profile.conditions(t)
    if not drives:
        values = {
            "mach": conditions.mach,
            "airspeed": conditions.airspeed_m_s,
            "altitude": conditions.altitude_m,
            "alpha": conditions.alpha_rad,
        }
        for quantity in filed:
            series[_FILE_COLUMNS[quantity]] = np.asarray(values[quantity], dtype=float)
        return series
    if load.angle_source == "commanded":
        delta = profile.command(t)[0]
    else:
        if measured_angle is None:
            raise ValueError("a measured-angle load's C_h needs the measured angle")
        delta = measured_angle
    series.update(
        mach=mach_number(conditions),
        airspeed_m_s=airspeed(conditions),
        altitude_m=conditions.altitude_m,
        alpha_rad=conditions.alpha_rad,
        dynamic_pressure_Pa=dynamic_pressure(conditions),
        hinge_moment_coeff=load.hinge_coefficient(conditions, delta),
    )
    return {
        name: np.broadcast_to(np.asarray(v, dtype=float), t.shape) for name, v in series.items()
    }


def _constant_sources(profile: Profile) -> dict[str, dict[str, Any]]:
    """Sources of a profile's constant flight conditions (synthetic and function profiles)."""
    flight = profile.flight

    def constant(field: str, **more: str) -> dict[str, Any]:
        value = getattr(flight, field)
        return {"source": "constant", "value": value, "field": f"profile.flight.{field}", **more}

    if flight.airspeed_m_s is not None:
        mach = {"source": "computed", "from": "air speed / ISA speed of sound"}
        speed = constant("airspeed_m_s")
    else:
        mach, speed = constant("mach"), {"source": "computed", "from": "Mach x ISA speed of sound"}
    return {
        "mach": mach,
        "airspeed_m_s": speed,
        "altitude_m": constant("altitude_m"),
        "alpha_rad": constant("alpha_deg", unit="deg"),
    }


def flight_sources(profile: Profile | None, load: LoadCalculator | None) -> dict[str, Any] | None:
    """Where each flight-condition column of a run came from, None for a run without a profile.

    ``drive_the_load`` says whether they drove its load (a hinge moment); each
    column is null when it is not stored, else ``source``: ``file`` (with the
    file and column), ``constant`` (the profile's ``flight`` value),
    ``default`` (no file column and no constant given), ``computed`` (with
    what from), or ``profile`` (a profile of another kind computed it).
    """
    if profile is None:
        return None
    drives = isinstance(load, HingeMomentLoad)
    filed = _file_channels(profile)
    if isinstance(profile, RecordedProfile):
        sources = profile.sources()
    elif hasattr(profile, "flight"):
        sources = _constant_sources(profile)
    else:  # a profile of another kind (a plug-in): its own conditions(t)
        given = {"source": "profile", "from": f"{type(profile).__name__}.conditions"}
        sources = dict.fromkeys(("mach", "airspeed_m_s", "altitude_m", "alpha_rad"), given)
    record: dict[str, Any] = {"drive_the_load": drives}
    if drives:
        record.update(sources)
        speed_source = sources["airspeed_m_s"]["source"]
        speed = {
            "computed": "Mach and ISA pressure",
            "profile": "the profile's Mach (ISA pressure) or air speed (ISA density)",
        }.get(speed_source, "air speed and ISA density")
        record["dynamic_pressure_Pa"] = {"source": "computed", "from": f"{speed} at the altitude"}
        coefficients = load.coefficients
        angle = f"the {load.angle_source} fin angle"
        if isinstance(coefficients, HingeTable):
            how = f"table {coefficients.file} at Mach and alpha + {angle}"
        else:
            how = f"linear coefficients at alpha and {angle}"
        record["hinge_moment_coeff"] = {"source": "computed", "from": how}
    else:
        kept = {_FILE_COLUMNS[q] for q in filed}
        record.update({name: sources[name] if name in kept else None for name in sources})
        record.update(dynamic_pressure_Pa=None, hinge_moment_coeff=None)
    return {"drive_the_load": drives, **{name: record.get(name) for name in FLIGHT_NAMES}}
