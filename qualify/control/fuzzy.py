"""Fuzzy basis functions: Gaussian sets, product inference, centre-average defuzzification.

With inputs x_1..x_m, each partitioned by n_i Gaussian sets
mu_ij(x) = exp(-((x - c_ij) / sigma_i)^2 / 2) with centres evenly spaced
over the input's range and a width sigma_i of ``width_factor`` spacings,
the rule r = (j_1, ..., j_m) fires with strength prod_i mu_ij_i(x_i), and the
normalised basis functions are

    xi_r(x) = prod_i mu_ij_i(x_i) / sum_r prod_i mu_ij_i(x_i)
            = prod_i [mu_ij_i(x_i) / sum_j mu_ij(x_i)]

(the sum of products factorises), so f_hat(x) = theta^T xi(x) needs only the
normalised memberships of each input. The weights theta are what adapts.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, NamedTuple

import numpy as np
from pydantic import Field, model_validator

from qualify.control.interface import M_OMEGA_A, M_OMEGA_M, M_THETA_A, M_TORQUE, M_TORQUE_REF
from qualify.fields import Finite, StrictModel
from qualify.jit import jit
from qualify.kinds import make_record, zero_record
from qualify.numerics import clamp

# input codes >= 0 are measurement indices; these two are computed by the controller
INPUT_TORQUE_ERROR = -1
INPUT_SLIDING = -2
INPUT_CODES = {
    "omega_m": M_OMEGA_M,
    "omega_a": M_OMEGA_A,
    "theta_a": M_THETA_A,
    "torque": M_TORQUE,
    "torque_ref": M_TORQUE_REF,
    "torque_error": INPUT_TORQUE_ERROR,
    "sliding": INPUT_SLIDING,
}
MAX_INPUTS = 3
MAX_SETS = 15


class FuzzyInputRecord(NamedTuple):
    """One input's Gaussian partition as the compiled basis reads it."""

    code: int  # measurement index, or INPUT_TORQUE_ERROR / INPUT_SLIDING
    c0: float  # first centre
    spacing: float  # between centres
    sets: int
    inverse_spacing: float
    inverse_sigma: float  # 1 / width
    ratio: float  # r = spacing / width
    decay: float  # exp(-r^2)


class FuzzyLayout(NamedTuple):
    """The fuzzy system's inputs (unused ones zero)."""

    n_inputs: int
    inputs: tuple[FuzzyInputRecord, FuzzyInputRecord, FuzzyInputRecord]


class FuzzyInput(StrictModel):
    """One input of the fuzzy system: which signal, its range (SI units of that signal), sets."""

    signal: Literal[
        "omega_m", "omega_a", "theta_a", "torque", "torque_ref", "torque_error", "sliding"
    ] = Field(
        description="omega_m, omega_a: motor and actuator speed [rad/s]; theta_a: actuator "
        "angle [rad]; torque, torque_ref, torque_error: measured, reference and error [Nm]; "
        "sliding: the sliding variable s [Nm/s]."
    )
    minimum: Finite = Field(description="Centre of the first set, in the signal's SI unit.")
    maximum: Finite = Field(
        description="Centre of the last set, in the signal's SI unit (above minimum)."
    )
    sets: Annotated[int, Field(ge=2, le=MAX_SETS)] = Field(
        7, description=f"Number of Gaussian sets (2 to {MAX_SETS}), centres evenly spaced."
    )
    width_factor: Annotated[float, Field(ge=0.05, le=10.0)] = Field(
        1.0,
        description="Gaussian width sigma in units of the centre spacing (at least 0.05: "
        "narrower sets no longer overlap in double precision).",
    )

    @model_validator(mode="after")
    def _ordered(self) -> FuzzyInput:
        if self.maximum <= self.minimum:
            raise ValueError(f"maximum ({self.maximum}) must exceed minimum ({self.minimum})")
        return self


class FuzzySystem(StrictModel):
    """Gaussian partitions of up to three inputs (centres evenly spaced over each range)."""

    inputs: list[FuzzyInput] = Field(
        default_factory=lambda: [
            FuzzyInput(signal="omega_m", minimum=-4.0, maximum=4.0, sets=9),
            FuzzyInput(signal="torque", minimum=-150.0, maximum=150.0, sets=5),
        ],
        min_length=1,
        max_length=MAX_INPUTS,
        description=f"One to {MAX_INPUTS} inputs; the rules are every combination of their "
        "sets (one adaptive weight each).",
    )

    @property
    def rules(self) -> int:
        """Number of rules (and adaptive weights): the product of the set counts."""
        return math.prod(i.sets for i in self.inputs)

    def layout(self) -> FuzzyLayout:
        """The record the compiled basis reads (:func:`fuzzy_basis`)."""
        records = []
        for i in self.inputs:
            spacing = (i.maximum - i.minimum) / (i.sets - 1)
            sigma = i.width_factor * spacing
            r = spacing / sigma
            records.append(
                make_record(
                    FuzzyInputRecord,
                    code=INPUT_CODES[i.signal],
                    c0=i.minimum,
                    spacing=spacing,
                    sets=i.sets,
                    inverse_spacing=1 / spacing,
                    inverse_sigma=1 / sigma,
                    ratio=r,
                    decay=math.exp(-r * r),
                )
            )
        records += [zero_record(FuzzyInputRecord)] * (MAX_INPUTS - len(records))
        return make_record(FuzzyLayout, n_inputs=len(self.inputs), inputs=records)


@jit
def _memberships(
    x: float,
    c0: float,
    spacing: float,
    sets: int,
    inverse_spacing: float,
    inverse_sigma: float,
    r: float,
    decay: float,
    mu: np.ndarray,
    at: int,
) -> float:
    """Gaussian memberships of x into mu[at : at + sets], relative to the nearest centre, with
    one exponential; returns the reciprocal of their sum (the normalisation).

    Relative to the nearest centre j* (its membership taken as 1: the
    normalisation divides it out), with d = (x - c_j*) / sigma,
    r = spacing / sigma and decay = exp(-r^2):
    mu_{j+1} / mu_j = exp(d r - r^2 / 2) decay^(j - j*) and
    mu_{j-1} / mu_j = exp(-d r - r^2 / 2) decay^(j* - j); the second start factor is
    decay over the first. Far outside the range the nearest set takes it all: the
    exponent is clamped to [-700, 700], so exp stays finite and non-zero (far below the
    first centre, with narrow sets, it underflowed to 0 and ``decay / up`` divided by it).
    """
    nearest = math.floor((x - c0) * inverse_spacing + 0.5)
    nearest = min(max(nearest, 0), sets - 1)
    d = (x - (c0 + nearest * spacing)) * inverse_sigma
    # views that start at 0 and indices from 0 up: the compiler drops numba's
    # negative-index wraparound (10 % of the AFSMC loop with it)
    input_mu = mu[at : at + sets]
    input_mu[nearest] = 1.0
    total = 1.0
    up = math.exp(min(max(d * r - 0.5 * r * r, -700.0), 700.0))
    factor = up
    value = 1.0
    above = input_mu[nearest + 1 :]
    for j in range(above.shape[0]):
        value *= factor
        factor *= decay
        value = value if value > 1e-300 else 0.0
        above[j] = value
        total += value
    factor = decay / up
    value = 1.0
    for j in range(nearest - 1, -1, -1):
        value *= factor
        factor *= decay
        value = value if value > 1e-300 else 0.0
        input_mu[j] = value
        total += value
    return 1.0 / total


@jit
def fuzzy_basis(
    layout: FuzzyLayout,
    measurement: np.ndarray,
    torque_error: float,
    sliding: float,
    scratch: np.ndarray,
    memberships_at: int,
    xi_at: int,
) -> None:
    """Write the normalised basis (one entry per rule) into scratch[xi_at:].

    ``layout`` describes the inputs (:meth:`FuzzySystem.layout`);
    ``scratch[memberships_at:]`` holds MAX_INPUTS x MAX_SETS memberships.
    """
    n_inputs = layout.n_inputs
    inputs = layout.inputs
    normalisation = 1.0
    for i in range(MAX_INPUTS):
        at = memberships_at + i * MAX_SETS
        if i >= n_inputs:
            scratch[at] = 1.0  # an absent input: one set, full membership
            continue
        term = inputs[i]
        code = term.code
        if code == INPUT_TORQUE_ERROR:
            x = torque_error
        elif code == INPUT_SLIDING:
            x = sliding
        else:
            x = measurement[code]
        normalisation *= _memberships(
            x,
            term.c0,
            term.spacing,
            term.sets,
            term.inverse_spacing,
            term.inverse_sigma,
            term.ratio,
            term.decay,
            scratch,
            at,
        )
    # rules are ordered with the first input varying fastest (views, as in _memberships)
    n1 = inputs[0].sets
    n2 = inputs[1].sets if n_inputs > 1 else 1
    n3 = inputs[2].sets if n_inputs > 2 else 1
    first = scratch[memberships_at : memberships_at + MAX_SETS]
    second = scratch[memberships_at + MAX_SETS : memberships_at + 2 * MAX_SETS]
    third = scratch[memberships_at + 2 * MAX_SETS : memberships_at + 3 * MAX_SETS]
    basis = scratch[xi_at : xi_at + n1 * n2 * n3]
    for j3 in range(n3):
        for j2 in range(n2):
            outer = second[j2] * third[j3] * normalisation
            row = basis[(j3 * n2 + j2) * n1 : (j3 * n2 + j2 + 1) * n1]
            for j1 in range(n1):
                row[j1] = first[j1] * outer


@jit
def fuzzy_estimate(weights: np.ndarray, basis: np.ndarray) -> float:
    """theta^T xi, summed in four interleaved partial sums.

    A fixed order (partial sum r mod 4, then (s0 + s1) + (s2 + s3)): the
    compiler can keep the four sums in one vector register without
    reassociating anything, so the result is the same on every CPU.
    """
    n = weights.shape[0]
    s0 = s1 = s2 = s3 = 0.0
    quads = n - n % 4
    for r in range(0, quads, 4):
        s0 += weights[r] * basis[r]
        s1 += weights[r + 1] * basis[r + 1]
        s2 += weights[r + 2] * basis[r + 2]
        s3 += weights[r + 3] * basis[r + 3]
    for r in range(quads, n):
        s0 += weights[r] * basis[r]
    return (s0 + s1) + (s2 + s3)


@jit
def adapt_weights(
    weights: np.ndarray, basis: np.ndarray, step: float, leak: float, bound: float
) -> None:
    """One Euler step of d theta/dt = -gamma s xi - gamma sigma theta, then |theta| <= bound.

    ``step`` is gamma s dt and ``leak`` gamma sigma dt.
    """
    for r in range(weights.shape[0]):
        weights[r] = clamp(weights[r] - step * basis[r] - leak * weights[r], bound)
