"""Model versus measurement: the log's command and torque reference simulated on the rig model.

The campaign's rig (with its actuator mode and the controller the rig ran) is
driven by the log's commanded angle (a not-a-knot cubic spline through the
resampled command, so the servo sees its rate and acceleration) and its
torque reference (likewise, with its derivatives for the controllers'
feedforward), on the same control grid. The model error compares readings
with readings: the model's torque-flange and encoder readings against the
log's measured torque and angle, sample by sample. Where the log's torque
reference (or command) excites a band, as a sine or a chirp does, the
frequency response of the log and of the model (T_meas / T_r, theta_meas /
theta_cmd) are given side by side: for a sinusoidal reference at its
frequency (least-squares phasors, as the double-ten metrics), otherwise from
Welch cross-spectra over 1 s Hann segments at the frequencies where the
reference carries at least 1 % of its peak power and the log's coherence is
at least 0.9 (a chirp's band).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from qualify.errors import QualifyError
from qualify.evaluate.metrics import response_ratio
from qualify.profiles.base import Command, FlightConditions
from qualify.profiles.synthetic import ConstantFlight
from qualify.rig import Rig
from qualify.sim import Scenario, SimOptions, simulate
from qualify.units import DEG_PER_RAD

# (log column, model column, reference column) of each comparison
COMPARED = {
    "torque": ("torque_meas_Nm", "torque_meas_Nm", "torque_ref_Nm"),
    "position": ("theta_a_meas_rad", "theta_a_meas_rad", "theta_cmd_rad"),
}
MIN_COHERENCE = 0.9
MAX_FREQUENCIES = 12  # listed per response, log-spaced over the coherent band


@dataclass(frozen=True)
class LoggedCommand:
    """The log's command as a profile: a cubic spline, held outside the record (SI)."""

    time_s: np.ndarray
    angle_rad: np.ndarray

    @property
    def duration_s(self) -> float:
        """Length of the record [s]."""
        return float(self.time_s[-1])

    def command(self, t: np.ndarray) -> Command:
        """Angle, rate and acceleration of the spline at times t."""
        spline = _spline(self.time_s, self.angle_rad)
        tc = np.clip(t, 0.0, self.duration_s)
        inside = (t >= 0.0) & (t <= self.duration_s)
        return (
            spline(tc),
            np.where(inside, spline(tc, 1), 0.0),
            np.where(inside, spline(tc, 2), 0.0),
        )

    def conditions(self, t: np.ndarray) -> FlightConditions:
        """The default flight conditions (the model check applies no load calculator)."""
        return ConstantFlight().at(t)


def _spline(t: np.ndarray, values: np.ndarray) -> Any:
    from scipy.interpolate import CubicSpline

    return CubicSpline(t, values)


def _reference(t: np.ndarray, values: np.ndarray) -> Any:
    spline = _spline(t, values)
    end = float(t[-1])

    def reference(times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tc = np.clip(times, 0.0, end)
        return spline(tc), spline(tc, 1), spline(tc, 2)

    return reference


def simulate_log(
    rig: Rig, controller: Any, actuator: str, log: pd.DataFrame, options: SimOptions
) -> pd.DataFrame:
    """The rig model driven by the log's command and torque reference, on the log's grid."""
    t = log.time_s.to_numpy()
    dt = 1.0 / options.control_rate_Hz
    scenario = Scenario(
        duration_s=t.size * dt,
        actuator=actuator,
        profile=LoggedCommand(t, log.theta_cmd_rad.to_numpy()),
        torque_ref=_reference(t, log.torque_ref_Nm.to_numpy()),
    )
    return simulate(rig, controller, scenario, options).signals


def _difference(log: pd.DataFrame, model: pd.DataFrame, quantity: str) -> dict[str, Any] | None:
    measured, simulated, _ = COMPARED[quantity]
    data = log[measured].to_numpy()
    if not np.isfinite(data).all():
        return None  # the log does not give it
    error = model[simulated].to_numpy() - data
    worst = int(np.argmax(np.abs(error)))
    factor, unit = (1.0, "Nm") if quantity == "torque" else (DEG_PER_RAD, "deg")
    return {
        f"rms_{unit}": float(np.sqrt(np.mean(error**2))) * factor,
        f"max_{unit}": float(abs(error[worst])) * factor,
        "time_of_max_s": float(log.time_s.iloc[worst]),
    }


def _sine(t: np.ndarray, reference: np.ndarray, rate_Hz: float) -> float | None:
    """The frequency of a sinusoidal reference (its spectrum's peak holds at least half of
    its power but the constant's), refined to the least-squares sine fit's; None otherwise."""
    from scipy.optimize import minimize_scalar
    from scipy.signal import periodogram

    f, power = periodogram(reference - reference.mean(), rate_Hz, window="hann")
    peak = int(np.argmax(power[1:-1])) + 1
    if power[peak - 1 : peak + 2].sum() < 0.5 * power[1:].sum():
        return None

    def residual(frequency: float) -> float:
        w = 2.0 * math.pi * frequency
        basis = np.column_stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)])
        return float(np.linalg.lstsq(basis, reference)[1].sum())

    bounds = (max(f[peak - 1], f[1] / 2), f[peak + 1])
    best = minimize_scalar(residual, bounds=bounds, method="bounded", options={"xatol": 1e-9})
    return float(best.x)


def _coherent_band(
    reference: np.ndarray, output: np.ndarray, rate_Hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies where the reference carries power (1 % of its peak) and the output is
    coherent with it, and their indices into the Welch spectra (1 s Hann segments)."""
    from scipy.signal import coherence, welch

    segment = min(reference.size, round(rate_Hz))
    f, pxx = welch(reference, rate_Hz, nperseg=segment)
    _, gamma = coherence(reference, output, rate_Hz, nperseg=segment)
    band = np.flatnonzero((f > 0) & (pxx >= 0.01 * pxx[1:].max()) & (gamma >= MIN_COHERENCE))
    if band.size > MAX_FREQUENCIES:
        wanted = np.geomspace(f[band[0]], f[band[-1]], MAX_FREQUENCIES)
        band = np.unique([band[np.argmin(np.abs(f[band] - w))] for w in wanted])
    return f[band], band


def _welch_ratio(reference: np.ndarray, output: np.ndarray, rate_Hz: float) -> np.ndarray:
    """output / reference from Welch cross- and auto-spectra (1 s Hann segments)."""
    from scipy.signal import csd, welch

    segment = min(reference.size, round(rate_Hz))
    _, pxx = welch(reference, rate_Hz, nperseg=segment)
    _, pxy = csd(reference, output, rate_Hz, nperseg=segment)
    return pxy / pxx


def frequency_responses(
    log: pd.DataFrame, model: pd.DataFrame, rate_Hz: float
) -> dict[str, list[dict[str, float]]]:
    """Log and model responses side by side, for each comparison the log has the channels
    of: at a sinusoidal reference's frequency (least-squares phasors), else at up to 12
    frequencies where the reference carries power and the log is coherent (Welch)."""
    t = log.time_s.to_numpy()
    responses: dict[str, list[dict[str, float]]] = {}
    for quantity, (measured, simulated, reference) in COMPARED.items():
        ref, out = log[reference].to_numpy(), log[measured].to_numpy()
        if not (np.isfinite(ref).all() and np.isfinite(out).all()) or np.ptp(ref) == 0.0:
            continue
        model_ref, model_out = model[reference].to_numpy(), model[simulated].to_numpy()
        frequency = _sine(t, ref, rate_Hz)
        if frequency is not None:
            pairs = [
                (
                    frequency,
                    response_ratio(t, out, ref, frequency),
                    response_ratio(t, model_out, model_ref, frequency),
                )
            ]
        else:
            f, band = _coherent_band(ref, out, rate_Hz)
            h_log = _welch_ratio(ref, out, rate_Hz)[band]
            h_model = _welch_ratio(model_ref, model_out, rate_Hz)[band]
            pairs = list(zip(f, h_log, h_model, strict=True))
        if pairs:
            responses[quantity] = [
                {
                    "frequency_Hz": float(f),
                    "log_gain": float(abs(a)),
                    "log_phase_deg": math.degrees(float(np.angle(a))),
                    "model_gain": float(abs(b)),
                    "model_phase_deg": math.degrees(float(np.angle(b))),
                }
                for f, a, b in pairs
            ]
    return responses


def model_check(
    rig: Rig, controller: Any, actuator: str, log: pd.DataFrame, options: SimOptions
) -> tuple[dict[str, Any], pd.DataFrame | None]:
    """The model error of a measured run (``error`` when the model could not be simulated)
    and the model's signals."""
    try:
        model = simulate_log(rig, controller, actuator, log, options)
    except QualifyError as exc:
        return {"error": f"the model could not be simulated: {exc}"}, None
    check: dict[str, Any] = {q: _difference(log, model, q) for q in COMPARED}
    check["frequency_response"] = frequency_responses(log, model, options.control_rate_Hz)
    return check, model
