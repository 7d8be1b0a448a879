"""Least-squares fit of a sinusoid of known frequency: the tests' phasor meter."""

from __future__ import annotations

import numpy as np


def phasor(t: np.ndarray, y: np.ndarray, frequency_Hz: float) -> complex:
    """Complex amplitude A e^{j phi} of y ~ A sin(w t + phi) + offset (fit over t)."""
    w = 2 * np.pi * frequency_Hz
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
    # a sin + b cos = Re{(a + j b) e^{j w t}} with the sine as reference: A e^{j phi} = a + j b
    return complex(a, b)


def steady_window(t: np.ndarray, frequency_Hz: float, settle_s: float, periods: int) -> np.ndarray:
    """Boolean mask of a whole number of periods starting at settle_s."""
    period = 1.0 / frequency_Hz
    return (t >= settle_s - 1e-12) & (t < settle_s + periods * period - 1e-12)
