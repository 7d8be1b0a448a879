"""What a torque controller of the loading motor sees, and how one plugs in.

A torque controller is a sampled-data system run at the control rate with a
zero-order hold on its output ``u`` [V] (the amplifier input). At each sample
it sees only what a real controller sees, the measurement vector below,
written by the rig's measurement chain (``qualify.rig.sensors``: sampled,
filtered, quantised, estimated), never the plant's state.

To add a controller (``docs/extending.md``): subclass :class:`TorqueController`
with its validated gains, a ``kind`` number and a parameter ``record`` (a
NamedTuple, :mod:`qualify.kinds`), write a compiled step function
``step(record, state, measurement, diagnostics) -> u`` and register the kind
in :data:`CONTROLLERS`: built in, in the table of :mod:`qualify.control.dispatch`
(one slot of the compiled bundle), or as a plug-in with
:func:`qualify.control.dispatch.register_controller`. The plant and the time
loop stay untouched.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from qualify.fields import StrictModel
from qualify.kinds import Family

# --- the measurement vector (written by the measure stage, qualify.sim.measure) ----
M_TIME = 0  # sample time [s]
M_TORQUE = 1  # torque flange reading [Nm] (filtered, gain/offset error, noise, converter step)
M_THETA_M = 2  # loading-motor encoder angle [rad] (whole counts)
M_OMEGA_M = 3  # loading-motor speed estimated from its encoder [rad/s]
M_THETA_A = 4  # actuator-side encoder angle [rad] (whole counts)
M_OMEGA_A = 5  # actuator-side speed estimated from its encoder [rad/s]
M_I_Q = 6  # loading drive's q-axis current reading [A]
M_TORQUE_REF = 7  # torque reference T_r [Nm]
M_TORQUE_REF_RATE = 8  # dT_r/dt [Nm/s]
M_TORQUE_REF_ACCEL = 9  # d2T_r/dt2 [Nm/s^2]
M_ACCEL_A = 10  # actuator acceleration estimate [rad/s^2] (filtered difference of M_OMEGA_A)
M_I_A = 11  # actuator motor current reading [A] (read by the actuator's servo)
N_MEASUREMENTS = 12


CONTROLLERS = Family("controller", edit_here="qualify/control/dispatch.py")


class TorqueController(StrictModel):
    """Base of the loading motor's torque controllers (validated gains, SI units).

    Subclasses define ``kind`` (its number in :data:`CONTROLLERS`), ``record``
    (the NamedTuple its step function reads), ``diagnostics`` (names with
    units of the internals recorded every sample), :meth:`parameters` and
    :meth:`initial_state`.
    """

    kind: ClassVar[int]
    record: ClassVar[type]
    diagnostics: ClassVar[tuple[str, ...]] = ()

    def parameters(self, control_period_s: float) -> Any:
        """The parameter record its step function reads (``qualify.kinds.make_record``)."""
        raise NotImplementedError

    def initial_state(self) -> np.ndarray:
        """The controller's internal state at t = 0 (float64, may be empty)."""
        return np.zeros(0)
