"""The sensors' Gaussian draws (qualify.sim.noise) against the normal distribution and an
independent xoshiro256**."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy import stats

from qualify.sim import noise
from qualify.sim.noise import seeded_state, standard_normal_table

MASK = 2**64 - 1


def reference_xoshiro(words: list[int], count: int) -> list[int]:
    """xoshiro256** as its authors give it, in plain Python integers."""
    s = list(words)
    out = []
    for _ in range(count):
        rotl = lambda x, k: ((x << k) | (x >> (64 - k))) & MASK  # noqa: E731
        out.append((rotl((s[1] * 5) & MASK, 7) * 9) & MASK)
        t = (s[1] << 17) & MASK
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = rotl(s[3], 45)
    return out


@njit
def _words(words: np.ndarray, count: int) -> np.ndarray:
    out = np.empty(count, dtype=np.uint64)
    state = (words[0], words[1], words[2], words[3])
    for n in range(count):
        out[n], state = noise.next_word(state)
    return out


@njit
def _tail_draws(words: np.ndarray, count: int) -> np.ndarray:
    out = np.empty(count)
    state = (words[0], words[1], words[2], words[3])
    for n in range(count):
        out[n], state = noise.tail_draw(state)
    return out


@pytest.fixture(scope="module")
def draws() -> np.ndarray:
    return standard_normal_table(20261223, 1, 4_000_000).ravel()


def test_the_generator_is_xoshiro256_starstar() -> None:
    words = seeded_state(42)
    # SplitMix64 of 42, its first output as published for that seed
    assert int(words[0]) == 0xBDD732262FEB6E95
    assert _words(words, 2000).tolist() == reference_xoshiro([int(w) for w in words], 2000)


def test_the_ziggurat_layers_have_equal_areas_and_close_at_the_top() -> None:
    x = noise.STEP * 2.0**52
    f = noise.HEIGHT
    areas = x[1:] * (f[2:] - f[1:-1])  # layer i >= 1: [0, x_i] x [f(x_i), f(x_i+1)]
    assert areas == pytest.approx(noise._V, rel=1e-8)  # _V has 12 digits
    tail = math.sqrt(math.pi / 2) * math.erfc(noise._R / math.sqrt(2))  # area beyond R
    assert noise._R * f[1] + tail == pytest.approx(noise._V, rel=1e-8)  # the base layer
    assert f[-1] == 1.0 and x[-1] > 0.0  # the top layer reaches the mode


def test_draws_follow_the_standard_normal(draws: np.ndarray) -> None:
    assert stats.kstest(draws, "norm").pvalue > 1e-3
    counts, _ = np.histogram(stats.norm.cdf(draws), 400)  # equiprobable bins, wedges included
    assert stats.chisquare(counts).pvalue > 1e-3
    assert abs(draws.mean()) < 4 / math.sqrt(draws.size)
    assert draws.std() == pytest.approx(1.0, abs=4 * math.sqrt(2 / draws.size))
    assert np.mean(draws < 0) == pytest.approx(0.5, abs=4 * 0.5 / math.sqrt(draws.size))


def test_the_tail_beyond_the_base_layer(draws: np.ndarray) -> None:
    beyond = np.abs(draws[np.abs(draws) > noise._R])
    expected = 2 * stats.norm.sf(noise._R) * draws.size  # about 1030
    assert abs(beyond.size - expected) < 4 * math.sqrt(expected)
    truncated = stats.truncnorm(a=noise._R, b=np.inf)
    assert stats.kstest(beyond, truncated.cdf).pvalue > 1e-3
    assert np.sum(draws[np.abs(draws) > noise._R] < 0) > 0.4 * beyond.size  # both signs


def test_a_seed_gives_its_own_table_every_time() -> None:
    first = standard_normal_table(7, 3, 1000)
    assert first.shape == (3, 1000)
    assert np.array_equal(first, standard_normal_table(7, 3, 1000))
    assert not np.array_equal(first, standard_normal_table(8, 3, 1000))
    # row after row: a longer table starts with the same draws
    assert np.array_equal(standard_normal_table(7, 1, 3000)[0, :1000], first[0])


def test_the_tail_sampler_draws_the_normal_beyond_the_base_layer() -> None:
    # the ~1000 tail draws of 4 million are too few to see a wrong tail: 300,000 of its own
    beyond = _tail_draws(seeded_state(3), 300_000)
    assert beyond.min() > noise._R
    truncated = stats.truncnorm(a=noise._R, b=np.inf)
    assert stats.kstest(beyond, truncated.cdf).pvalue > 1e-3
    assert beyond.mean() == pytest.approx(truncated.mean(), abs=4 * truncated.std() / 550)


def test_the_first_draws_of_seed_0_are_pinned() -> None:
    # the bit layout, the tables and the seeding: a change here changes every seeded run
    assert standard_normal_table(0, 1, 6).tolist() == [
        [
            0.7113357012458009,
            -1.689698078328486,
            0.0849412390010176,
            -0.9312071416875556,
            1.330171582926225,
            1.0901028373388681,
        ]
    ]


def test_a_seed_is_a_non_negative_integer() -> None:
    assert np.array_equal(seeded_state(np.int64(5)), seeded_state(5))
    with pytest.raises(ValueError, match="non-negative"):
        seeded_state(-1)
    with pytest.raises(TypeError):
        seeded_state(1.5)
