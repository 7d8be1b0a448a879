"""The torque controllers' kinds, and the compiled switch over the built-in ones.

The table :data:`BUILT_IN` registers every built-in controller kind in
:data:`~qualify.control.interface.CONTROLLERS` (kind number, class, compiled
step, slot). The time loop (:mod:`qualify.sim.kernel`) receives a
:class:`ControllerBundle`: the kind number and one record per slot (the unused
ones zero), and :func:`builtin_controller_step` switches on the number, so
one compiled kernel serves every built-in controller.

Making a kind built-in is this file only: its row in :data:`BUILT_IN`, its
slot in :class:`ControllerBundle` (if its record is new) and its branch in
:func:`builtin_controller_step`. The registry checks at import that numbers
and names are unique, that every record is a NamedTuple of plain fields and
that bundle and table agree; a test (``tests/test_extending.py``) checks that
every kind has its branch. A plug-in kind (:func:`register_controller`) needs
no edit here: the kernel is compiled again with its step in place of
:func:`builtin_controller_step` (:func:`qualify.sim.kernel.kernel_for`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydantic import ValidationError

from qualify.control.interface import CONTROLLERS, TorqueController
from qualify.control.open_loop import OPEN_LOOP_KIND, OpenLoop, OpenLoopRecord, open_loop_step
from qualify.control.pid import PID_FF_KIND, PidFeedforward, PidRecord, pid_feedforward_step
from qualify.control.sliding_mode import (
    AFSMC_KIND,
    SMC_KIND,
    AdaptiveFuzzySlidingMode,
    SlidingMode,
    SlidingModeRecord,
    sliding_mode_step,
)
from qualify.jit import jit
from qualify.kinds import Kind, KindError


class ControllerBundle(NamedTuple):
    """What the kernel's built-in dispatch reads: the kind, and one record per slot."""

    kind: int
    open_loop: OpenLoopRecord
    sliding_mode: SlidingModeRecord
    pid_ff: PidRecord


# kind number, class, compiled step, slot in ControllerBundle
BUILT_IN = (
    (OPEN_LOOP_KIND, OpenLoop, open_loop_step, "open_loop"),
    (AFSMC_KIND, AdaptiveFuzzySlidingMode, sliding_mode_step, "sliding_mode"),
    (SMC_KIND, SlidingMode, sliding_mode_step, "sliding_mode"),
    (PID_FF_KIND, PidFeedforward, pid_feedforward_step, "pid_ff"),
)


def register_controller(cls: type[TorqueController], step, slot: str | None = None) -> Kind:
    """Register a controller class with its compiled step; ``slot`` None makes it a plug-in.

    Raises :class:`qualify.kinds.KindError` if its number or YAML ``type`` is
    taken, its record is not a plain NamedTuple, or ``kind`` differs from the
    class's.
    """
    number = cls.__dict__.get("kind")
    name = cls.model_fields["type"].default if "type" in cls.model_fields else cls.__name__
    owner = f"{cls.__module__}.{cls.__qualname__}"
    if number is None:
        raise KindError(f"controller {owner}: define the class variable 'kind' (its number)")
    return CONTROLLERS.register(
        number, name, cls.record, step, slot, owner, example=_defaults(cls, EXAMPLE_PERIOD_S)
    )


EXAMPLE_PERIOD_S = 1e-4  # the control period the import-time check builds records with


def _defaults(cls: type, *args: object):
    """Build the record of ``cls()`` (None if the class has required parameters)."""
    try:
        instance = cls()
    except ValidationError:
        return None
    return lambda: instance.parameters(*args)


CONTROLLERS.register_built_ins(BUILT_IN, register_controller, ControllerBundle)


def controller_argument(controller: TorqueController, control_period_s: float):
    """What the kernel receives for ``controller``: the bundle, or a plug-in's record."""
    return CONTROLLERS.compiled_argument(controller.kind, controller.parameters(control_period_s))


@jit
def builtin_controller_step(
    controller: ControllerBundle,
    state: np.ndarray,
    measurement: np.ndarray,
    diagnostics: np.ndarray,
) -> float:
    """Run one sample of the built-in controller of kind ``controller.kind``; returns u [V]
    (NaN if the kind has no branch)."""
    kind = controller.kind
    if kind in (AFSMC_KIND, SMC_KIND):
        return sliding_mode_step(controller.sliding_mode, state, measurement, diagnostics)
    if kind == PID_FF_KIND:
        return pid_feedforward_step(controller.pid_ff, state, measurement, diagnostics)
    if kind == OPEN_LOOP_KIND:
        return open_loop_step(controller.open_loop, state, measurement, diagnostics)
    return np.nan


def plugin_step(controller_argument) -> object:
    """The compiled step of a plug-in controller's record (the kernel's twin calls it)."""
    step = CONTROLLERS.plugin_step(type(controller_argument))
    if step is None:
        raise KindError(f"no plug-in controller kind has the record {type(controller_argument)}")
    return step
