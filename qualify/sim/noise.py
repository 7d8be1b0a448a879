"""Gaussian draws for the sensors' noise: Marsaglia and Tsang's ziggurat on xoshiro256**.

Compiled, because the noise table of a run (3 channels at the control rate, 300,000
draws for 10 s at 10 kHz) took numpy's generator 4.3 ms, about a tenth of the run (2.1 ms
here). The same seed gives the same table on every machine whose libm gives the same
``exp`` and ``log1p`` (as with numpy's generator).

The ziggurat (G. Marsaglia, W. W. Tsang, "The ziggurat method for generating random
variables", J. Stat. Softw. 5(8), 2000) covers the half density f(x) = exp(-x^2/2) with
256 layers of equal area ``_V``: layer 0 is the base [0, R] x [0, f(R)] with the tail
beyond R; layer i >= 1 is [0, x_i] x [f(x_i), f(x_i+1)], x decreasing to x_256 = 0. A
draw picks a layer and a point x in it; inside the next layer's width it is accepted at
once (98.5 % of draws), otherwise in the tail by Marsaglia's exponential method, and in a
wedge by comparing a uniform height with f(x). The generator is xoshiro256** (D.
Blackman, S. Vigna, 2018), seeded by SplitMix64.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from qualify.jit import borrowed, jit

LAYERS = 256
_R = 3.6541528853610088  # right edge of the base layer
_V = 4.92867323399e-3  # area of each layer (the base with its tail)
_MANTISSA = 2.0**52
_MASK = 2**64 - 1


def _ziggurat() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per layer: the width of a mantissa step, the mantissa below which a point lies under
    the curve (the next layer's width), and the heights f(x_i) (f(x_256) = 1)."""
    x = np.zeros(LAYERS + 1)
    x[0] = _V / math.exp(-0.5 * _R * _R)  # the base's width, its tail included
    x[1] = _R
    for i in range(1, LAYERS - 1):
        x[i + 1] = math.sqrt(-2.0 * math.log(math.exp(-0.5 * x[i] * x[i]) + _V / x[i]))
    step = x[:LAYERS] / _MANTISSA
    inside = np.floor(_MANTISSA * x[1:] / x[:LAYERS]).astype(np.uint64)
    return step, inside, np.exp(-0.5 * x * x)


STEP, INSIDE, HEIGHT = _ziggurat()


def seeded_state(seed: int) -> np.ndarray:
    """xoshiro256**'s four words from ``seed`` (a non-negative integer, taken modulo 2^64)
    by SplitMix64."""
    seed = operator.index(seed)  # a numpy integer as well; not a float
    if seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed}")
    words = []
    z = seed & _MASK
    for _ in range(4):
        z = (z + 0x9E3779B97F4A7C15) & _MASK
        w = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        w = ((w ^ (w >> 27)) * 0x94D049BB133111EB) & _MASK
        words.append(w ^ (w >> 31))
    return np.array(words, dtype=np.uint64)


@jit
def _rotl(x: np.uint64, k: int) -> np.uint64:
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@jit
def next_word(state: tuple) -> tuple:
    """The next 64 random bits of xoshiro256** and its next state (four uint64 words:
    the state is a value, so that the compiler keeps it in registers)."""
    s0, s1, s2, s3 = state
    result = _rotl(s1 * np.uint64(5), 7) * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    return result, (s0, s1, s2, _rotl(s3, 45))


@jit
def _uniform(state: tuple) -> tuple:
    """Uniform on [0, 1) (53 bits), and the next state."""
    bits, state = next_word(state)
    return float(bits >> np.uint64(11)) * (1.0 / 9007199254740992.0), state


@jit
def tail_draw(state: tuple) -> tuple:
    """|x| of a normal draw given |x| > R (Marsaglia's method: R + e1 / R for exponential
    e1, kept when 2 e2 > (e1 / R)^2), and the next state."""
    while True:
        u, state = _uniform(state)
        beyond = -math.log1p(-u) / _R
        u, state = _uniform(state)
        if -2.0 * math.log1p(-u) > beyond * beyond:
            return _R + beyond, state


@jit
def standard_normal(state: tuple, step: np.ndarray, inside: np.ndarray, height: np.ndarray):
    """One draw of N(0, 1) and the next state (the ziggurat's tables: :data:`STEP`,
    :data:`INSIDE`, :data:`HEIGHT`)."""
    while True:
        bits, state = next_word(state)
        layer = np.int64(bits & np.uint64(0xFF))
        negative = (bits >> np.uint64(8)) & np.uint64(1)
        mantissa = bits >> np.uint64(12)
        x = float(mantissa) * step[layer]
        if mantissa < inside[layer]:
            return (-x if negative else x), state
        if layer == 0:
            beyond, state = tail_draw(state)
            return (-beyond if negative else beyond), state
        u, state = _uniform(state)
        if height[layer] + u * (height[layer + 1] - height[layer]) < math.exp(-0.5 * x * x):
            return (-x if negative else x), state


@jit
def _fill(words: np.ndarray, out: np.ndarray, step, inside, height) -> None:
    # borrowed views: counting references to the arrays at every draw took 40 ns of 45
    out, step, inside, height = borrowed(out), borrowed(step), borrowed(inside), borrowed(height)
    state = (words[0], words[1], words[2], words[3])
    for n in range(out.shape[0]):
        out[n], state = standard_normal(state, step, inside, height)


def standard_normal_table(seed: int, rows: int, columns: int) -> np.ndarray:
    """A (rows, columns) table of N(0, 1) draws from ``seed``, row after row."""
    table = np.empty(rows * columns)
    _fill(seeded_state(seed), table, STEP, INSIDE, HEIGHT)
    return table.reshape(rows, columns)
