"""What a measured run's report page shows beyond a simulated run's: its log and model check."""

from __future__ import annotations

from typing import Any

from qualify.sinks.values import number

MODEL_FILE = "model.parquet"  # the model check's simulated signals, beside the run's
MODEL_OVERLAYS = ("torque_meas_Nm", "theta_a_meas_rad")  # shown over the log's as model_<name>
_ERRORS = {"torque": ("Torque (flange reading)", "Nm"), "position": ("Position (encoder)", "deg")}


def measured_page(measured: dict[str, Any] | None) -> dict[str, Any] | None:
    """The run page's measured section: the log with its size and SHA-256, the channels
    read, warnings, and the model check's errors and frequency responses as text."""
    if not measured:
        return None
    check = measured.get("model_check") or {}
    errors = [
        {
            "quantity": title,
            "rms": number(check[q][f"rms_{unit}"], unit),
            "max": number(check[q][f"max_{unit}"], unit),
            "at": number(check[q]["time_of_max_s"], "s"),
        }
        for q, (title, unit) in _ERRORS.items()
        if check.get(q)
    ]
    responses = [
        {
            "quantity": _ERRORS[q][0],
            "frequency": number(r["frequency_Hz"], "Hz"),
            "log": f"{number(r['log_gain'])} / {number(r['log_phase_deg'], 'deg')}",
            "model": f"{number(r['model_gain'])} / {number(r['model_phase_deg'], 'deg')}",
        }
        for q, rows in (check.get("frequency_response") or {}).items()
        for r in rows
    ]
    return {
        **measured,
        "warnings": measured.get("warnings", []),
        "channels_text": ", ".join(f"{q} ← {c}" for q, c in measured.get("channels", {}).items()),
        "model_checked": bool(check),
        "model_error": check.get("error"),
        "errors": errors,
        "responses": responses,
    }
