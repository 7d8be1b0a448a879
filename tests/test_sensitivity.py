"""The Monte Carlo review's rank correlations against cases whose answer is known in closed
form, and the sentence that names the most sensitive parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import spearmanr

from qualify.sinks.sensitivity import (
    LITTLE,
    Correlation,
    away_text,
    chance_level,
    rank_correlation,
    sentence,
)


def test_one_swapped_pair_of_ten_gives_the_textbook_rho() -> None:
    """rho = 1 - 6 sum(d^2) / (n (n^2 - 1)): two neighbours swapped, sum(d^2) = 2."""
    x = np.arange(1.0, 11.0)
    y = x.copy()
    y[[3, 4]] = y[[4, 3]]
    c = rank_correlation("k", list(y), list(x))
    assert c.rho == pytest.approx(1 - 6 * 2 / (10 * 99), abs=1e-12)
    assert c.rho == pytest.approx(spearmanr(x, y).statistic, abs=1e-12)
    assert c.runs == 10 and not c.non_monotone


def test_any_monotone_dependence_is_plus_or_minus_one() -> None:
    x = np.random.default_rng(3).normal(950.0, 60.0, 120)
    rising = rank_correlation("k", list(np.exp(x / 100)), list(x))
    falling = rank_correlation("k", list(-(x**3)), list(x))
    assert rising.rho == pytest.approx(1.0, abs=1e-12)
    assert falling.rho == pytest.approx(-1.0, abs=1e-12)
    words = sentence("TT-1", [rising])
    assert words.startswith("TT-1 rises strongly with k (Spearman rho 1.00)")
    assert sentence("TT-1", [falling]).startswith(
        "TT-1 falls strongly as k rises (Spearman rho -1.00)"
    )


def test_ties_are_ranked_as_scipy_ranks_them() -> None:
    x = [1.0, 2.0, 2.0, 3.0, 4.0, 4.0, 5.0]
    y = [2.0, 1.0, 3.0, 3.0, 5.0, 4.0, 4.0]
    assert rank_correlation("k", y, x).rho == pytest.approx(spearmanr(x, y).statistic, abs=1e-12)


def test_a_trough_at_the_median_is_seen_where_rho_sees_nothing() -> None:
    """y = x^2 over x symmetric about 0: rho is 0 by symmetry, the metric follows |x - 0|."""
    x = np.arange(-5.0, 6.0)
    c = rank_correlation("k", list(x**2), list(x))
    assert c.rho == pytest.approx(0.0, abs=1e-12)
    assert c.away == pytest.approx(1.0, abs=1e-12) and c.median == 0.0
    assert c.non_monotone and c.dependence == pytest.approx(1.0)
    assert away_text(c) == "∪ 1.00"
    assert sentence("TT-1", [c]).startswith(
        "TT-1 rises strongly as k moves away from its median 0 either way "
        "(rank correlation with that distance 1.00; Spearman rho 0.00 does not show it)"
    )
    peak = rank_correlation("k", list(-(x**2)), list(x))
    assert away_text(peak) == "∩ 1.00" and "falls strongly as k moves away" in sentence("P", [peak])


def test_ranked_within_matrix_cells_the_matrix_does_not_hide_the_dependence() -> None:
    """Two cells with the same draws and y = x + 100 cell: within each cell y follows x exactly,
    which pooled ranks (one cell's values all above the other's) blur."""
    x = np.random.default_rng(5).uniform(0.9, 1.1, 40)
    xs = np.concatenate([x, x])
    cells = [0] * 40 + [1] * 40
    ys = xs + 100.0 * np.array(cells)
    within = rank_correlation("k", list(ys), list(xs), cells)
    assert within.rho == pytest.approx(1.0, abs=1e-12) and within.cells == 2
    assert spearmanr(xs, ys).statistic < 0.6  # pooled
    # a cell with a single run tells nothing; one with every run the same, neither
    alone = rank_correlation("k", [1.0, 2.0, 3.0], [1.0, 2.0, 3.0], ["a", "b", "c"])
    assert alone.rho is None and alone.reason == "a single run in each matrix cell"


@pytest.mark.parametrize(
    ("metric", "values", "reason"),
    [
        ([1.0, 2.0], [1.0, 2.0], "fewer than 3 runs with a value"),
        ([1.0, None, 2.0, math.nan], [1.0, 2.0, 3.0, 4.0], "fewer than 3 runs with a value"),
        ([1.0, 1.0, 1.0, 1.0], [1.0, 2.0, 3.0, 4.0], "the metric is the same in every run"),
        ([1.0, 2.0, 3.0, 4.0], [7.0, 7.0, 7.0, 7.0], "the parameter is the same in every run"),
    ],
)
def test_an_undefined_correlation_says_why_and_never_prints_nan(metric, values, reason) -> None:
    c = rank_correlation("k", metric, values)
    assert (c.rho, c.away, c.reason) == (None, None, reason)
    words = sentence("TT-1", [c])
    assert words == f"TT-1: the rank correlation is undefined ({reason})."
    assert "nan" not in words.lower()
    with_others = sentence("TT-1", [Correlation("j", 0.5, 10), c])
    assert with_others.endswith(f"; rho is undefined for k ({reason}).")


def test_the_sentence_names_the_largest_and_says_how_strong_and_which_way() -> None:
    k, j, f = (
        "rig.shaft.stiffness_Nm_per_rad",
        "rig.loading_motor.inertia_kg_m2",
        "rig.friction.coulomb_Nm",
    )
    correlations = [Correlation(j, -0.1, 120), Correlation(k, 0.82, 120), Correlation(f, 0.05, 120)]
    assert sentence("TT-1", correlations) == (
        f"TT-1 rises strongly with {k} (Spearman rho 0.82); "
        f"the other parameters matter little (|rho| < {LITTLE:g})."
    )
    correlations = [Correlation(k, -0.55, 120), Correlation(j, 0.3, 120), Correlation(f, 0.05, 120)]
    assert sentence("TT-2", correlations) == (
        f"TT-2 falls moderately as {k} rises (Spearman rho -0.55); then {j} (rho 0.30); "
        f"{f} matters little (|rho| < 0.2)."
    )
    assert sentence("PT-2", [Correlation(k, 0.12, 120), Correlation(j, -0.15, 120)]) == (
        f"PT-2 follows none of the dispersed parameters: every |rho| < 0.2 "
        f"(the largest, -0.15, with {j})."
    )
    assert (
        sentence("PT-2", [Correlation(k, 0.25, 120)])
        == f"PT-2 rises weakly with {k} (Spearman rho 0.25)."
    )


def test_the_chance_level_is_two_standard_errors_of_rho() -> None:
    assert chance_level(120) == pytest.approx(2 / math.sqrt(119))
    assert chance_level(80, cells=2) == pytest.approx(2 / math.sqrt(78))
    assert chance_level(4) is None  # 2 / sqrt(3) > 1: too few runs to tell
