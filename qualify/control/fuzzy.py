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
from typing import Annotated, Literal

import numpy as np
from numba import njit
from pydantic import Field, model_validator

from qualify.control.interface import M_OMEGA_A, M_OMEGA_M, M_THETA_A, M_TORQUE, M_TORQUE_REF
from qualify.fields import Finite, StrictModel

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
FIELDS_PER_INPUT = 5  # code, first centre, spacing, number of sets, width


class FuzzyInput(StrictModel):
    """One input of the fuzzy system: which signal, its range (SI units of that signal), sets."""

    signal: Literal[
        "omega_m", "omega_a", "theta_a", "torque", "torque_ref", "torque_error", "sliding"
    ]
    minimum: Finite
    maximum: Finite
    sets: Annotated[int, Field(ge=2, le=MAX_SETS)] = 7
    width_factor: Annotated[float, Field(gt=0.0, le=10.0)] = Field(
        1.0, description="Gaussian width sigma in units of the centre spacing."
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
    )

    @property
    def rules(self) -> int:
        """Number of rules (and adaptive weights): the product of the set counts."""
        return math.prod(i.sets for i in self.inputs)

    def layout(self) -> np.ndarray:
        """Flat description the compiled code reads: n, then (code, c0, spacing, sets, sigma)."""
        out = [float(len(self.inputs))]
        for i in self.inputs:
            spacing = (i.maximum - i.minimum) / (i.sets - 1)
            sigma = i.width_factor * spacing
            out += [float(INPUT_CODES[i.signal]), i.minimum, spacing, float(i.sets), sigma]
        return np.array(out)


@njit(cache=True)
def fuzzy_basis(
    layout: np.ndarray,
    measurement: np.ndarray,
    torque_error: float,
    sliding: float,
    memberships: np.ndarray,
    xi: np.ndarray,
) -> None:
    """Write the normalised basis xi (one entry per rule) for the current inputs.

    ``memberships`` is scratch space of MAX_INPUTS x MAX_SETS.
    """
    n_inputs = int(layout[0])
    for i in range(n_inputs):
        base = 1 + FIELDS_PER_INPUT * i
        code = int(layout[base])
        if code == INPUT_TORQUE_ERROR:
            x = torque_error
        elif code == INPUT_SLIDING:
            x = sliding
        else:
            x = measurement[code]
        c0, spacing, sets = layout[base + 1], layout[base + 2], int(layout[base + 3])
        sigma = layout[base + 4]
        total = 0.0
        for j in range(sets):
            d = (x - (c0 + j * spacing)) / sigma
            exponent = 0.5 * d * d
            mu = math.exp(-exponent) if exponent < 700.0 else 0.0
            memberships[i, j] = mu
            total += mu
        if total > 0.0:
            for j in range(sets):
                memberships[i, j] /= total
        else:  # far outside the range: the nearest edge set takes it all
            for j in range(sets):
                memberships[i, j] = 0.0
            memberships[i, 0 if x < c0 else sets - 1] = 1.0
    # rules are ordered with the first input varying fastest; absent inputs have one set
    n1 = int(layout[1 + 3])
    n2 = int(layout[1 + FIELDS_PER_INPUT + 3]) if n_inputs > 1 else 1
    n3 = int(layout[1 + 2 * FIELDS_PER_INPUT + 3]) if n_inputs > 2 else 1
    if n_inputs < 2:
        memberships[1, 0] = 1.0
    if n_inputs < 3:
        memberships[2, 0] = 1.0
    r = 0
    for j3 in range(n3):
        for j2 in range(n2):
            outer = memberships[1, j2] * memberships[2, j3]
            for j1 in range(n1):
                xi[r] = memberships[0, j1] * outer
                r += 1
