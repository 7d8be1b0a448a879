"""The compiled switch from a controller's ``kind`` to its step function.

Registering a new torque controller is one branch here; the time loop in
:mod:`qualify.sim.kernel` calls only :func:`torque_controller_step`.
"""

from __future__ import annotations

import numpy as np

from qualify.control.open_loop import OPEN_LOOP_KIND, open_loop_step
from qualify.control.pid import PID_FF_KIND, pid_feedforward_step
from qualify.control.sliding_mode import AFSMC_KIND, SMC_KIND, sliding_mode_step
from qualify.jit import jit


@jit
def torque_controller_step(
    kind: int,
    params: np.ndarray,
    state: np.ndarray,
    measurement: np.ndarray,
    diagnostics: np.ndarray,
) -> float:
    """Run one sample of the controller of the given kind; returns u [V] (NaN if unknown)."""
    if kind in (AFSMC_KIND, SMC_KIND):
        return sliding_mode_step(params, state, measurement, diagnostics)
    if kind == PID_FF_KIND:
        return pid_feedforward_step(params, state, measurement, diagnostics)
    if kind == OPEN_LOOP_KIND:
        return open_loop_step(params, state, measurement, diagnostics)
    return np.nan
