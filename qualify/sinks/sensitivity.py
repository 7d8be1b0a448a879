"""Which dispersed parameter a criterion's metric follows, over a campaign's Monte Carlo runs.

For each criterion and each dispersed parameter, over the runs where both have a finite
value, ranked within each matrix cell when the campaign has several (so that the matrix's own
effect, another frequency or controller, does not hide what a parameter does within a cell):

- ``rho``, Spearman's rank correlation of the metric with the parameter: +1 when the metric
  rises whenever the parameter does, -1 when it falls, near 0 when it follows no monotone
  trend;
- ``away``, Spearman's rank correlation of the metric with the parameter's distance from its
  median: near +1 when the metric rises as the parameter moves away from the median either
  way (a trough at the median: a controller tuned to the nominal plant does worst at both
  ends), near -1 when it falls (a peak). It is what rho cannot see: for such a dependence
  rho is near 0.

Both are undefined (None, never nan) with fewer than 3 such runs or when the metric or the
parameter is the same in every one of them. A pair's dependence is the larger of |rho| and
|away|, ``away`` counting only when it is the larger one and at least :data:`LITTLE`.
:func:`sentence` names the parameter with the largest dependence and says in words how
strongly, and which way, the metric follows it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import rankdata

from qualify.io.files import finite_number
from qualify.sinks.values import number

MIN_RUNS = 3
LITTLE = 0.2  # a dependence below this: the parameter matters little
STRENGTHS = ((0.7, "strongly"), (0.4, "moderately"), (LITTLE, "weakly"))


@dataclass(frozen=True)
class Correlation:
    """How one metric follows one parameter over ``runs`` runs: ``rho`` (monotone) and
    ``away`` (with the distance from the parameter's ``median``); both None when undefined,
    and ``reason`` says why."""

    parameter: str
    rho: float | None
    runs: int
    reason: str = ""
    away: float | None = None
    median: float | None = None
    cells: int = 1  # the matrix cells it was ranked within

    @property
    def non_monotone(self) -> bool:
        """Whether the metric follows the distance from the median more than the parameter."""
        if self.away is None or self.rho is None:
            return False
        return abs(self.away) >= LITTLE and abs(self.away) > abs(self.rho)

    @property
    def dependence(self) -> float:
        """How strongly the metric follows the parameter: |away| for a non-monotone
        dependence, else |rho| (0 when undefined)."""
        if self.rho is None:
            return 0.0
        return abs(self.away or 0.0) if self.non_monotone else abs(self.rho)


def finite_values(values: Sequence[object] | np.ndarray) -> np.ndarray:
    """``values`` as floats, NaN where one is not a finite number (None, a flag, inf); a
    float array is taken as it is (its infinities count as not finite). Convert a list
    once when it is correlated with several others."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64:
        return values
    numbers = (finite_number(v) for v in values)
    return np.array([math.nan if n is None else n for n in numbers], dtype=float)


def cell_codes(cells: Sequence[object] | np.ndarray | None, runs: int) -> np.ndarray:
    """Each of ``runs`` runs' matrix cell as a number from 0 (all 0 without cells; an
    int64 array, as this function makes, numbered again from 0 in order of its values)."""
    if cells is None:
        return np.zeros(runs, dtype=np.int64)
    if len(cells) != runs:
        raise ValueError(f"{len(cells)} matrix cells for {runs} runs")
    if isinstance(cells, np.ndarray) and cells.dtype == np.int64:
        return np.unique(cells, return_inverse=True)[1].reshape(-1)  # any codes: 0, 1, ...
    index: dict[object, int] = {}
    return np.array([index.setdefault(c, len(index)) for c in cells], dtype=np.int64)


def _centred_ranks(values: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Each value's rank within its cell (ties averaged), less the cell's mean rank."""
    out = np.empty_like(values)
    for cell in np.unique(cells):
        chosen = cells == cell
        ranks = rankdata(values[chosen])
        out[chosen] = ranks - ranks.mean()
    return out


def _spearman(x: np.ndarray, y: np.ndarray, cells: np.ndarray) -> float | None:
    """Spearman's rho within cells: the correlation of the values' ranks taken within each
    cell. With one cell it is Spearman's rho (scipy.stats.spearmanr); with several, the
    matrix's own effect on the metric (another frequency, another controller) does not
    hide the dependence inside each cell."""
    rx, ry = _centred_ranks(x, cells), _centred_ranks(y, cells)
    scale = math.sqrt(float(np.sum(rx * rx)) * float(np.sum(ry * ry)))
    return None if scale == 0 else float(np.clip(np.sum(rx * ry) / scale, -1.0, 1.0))


def rank_correlation(
    parameter: str,
    metric: Sequence[float | None] | np.ndarray,
    values: Sequence[float | None] | np.ndarray,
    cells: Sequence[object] | np.ndarray | None = None,
) -> Correlation:
    """How ``metric`` follows ``values`` (paired by run) over the runs where both are finite;
    with ``cells`` (each run's matrix cell), ranked within each cell. Each may be given as
    :func:`finite_values` and :func:`cell_codes` make them."""
    metric, values = finite_values(metric), finite_values(values)
    if metric.shape != values.shape:
        raise ValueError(f"{parameter}: {metric.size} metric values for {values.size} runs")
    codes = cell_codes(cells, metric.size)
    both = np.isfinite(metric) & np.isfinite(values)
    runs = int(np.count_nonzero(both))
    if runs < MIN_RUNS:
        return Correlation(parameter, None, runs, f"fewer than {MIN_RUNS} runs with a value")
    y, x, cell = metric[both], values[both], codes[both].astype(float)
    rho = _spearman(x, y, cell)
    if rho is None or np.ptp(y) == 0 or np.ptp(x) == 0:
        if np.ptp(y) == 0:
            reason = "the metric is the same in every run"
        elif np.ptp(x) == 0:
            reason = "the parameter is the same in every run"
        elif np.bincount(cell.astype(int)).max() < 2:
            reason = "a single run in each matrix cell"
        else:
            reason = "nothing varies within a matrix cell"
        return Correlation(parameter, None, runs, reason)
    medians = {c: float(np.median(x[cell == c])) for c in np.unique(cell)}
    distance = np.abs(x - np.array([medians[c] for c in cell]))
    away = _spearman(distance, y, cell)
    return Correlation(
        parameter, rho, runs, away=away, median=float(np.median(x)), cells=len(medians)
    )


def rho_text(rho: float | None) -> str:
    """rho to two decimals (``0.82``, ``-0.35``), ``undefined`` when it is."""
    return "undefined" if rho is None else f"{rho:.2f}"


def away_text(c: Correlation) -> str:
    """A non-monotone dependence in short: ``∪ 0.97`` (a trough at the median), ``∩ 0.90``
    (a peak); empty for a monotone one."""
    if not c.non_monotone or c.away is None:
        return ""
    return f"{'∪' if c.away > 0 else '∩'} {abs(c.away):.2f}"


def chance_level(runs: int, cells: int = 1) -> float | None:
    """|rho| that chance alone reaches about one time in twenty for ``runs`` independent
    runs ranked within ``cells`` cells: two standard errors of rho under no dependence,
    2 / sqrt(runs - cells); None when that is 1 or more (too few runs to tell)."""
    if runs - cells < 1:
        return None
    level = 2.0 / math.sqrt(runs - cells)
    return level if level < 1.0 else None


def _strength(dependence: float) -> str:
    return next(word for bound, word in STRENGTHS if dependence >= bound)


def _follows(c: Correlation) -> str:
    """How the metric follows the parameter, in words, after the criterion's id."""
    if c.non_monotone and c.away is not None and c.rho is not None:
        way = "rises" if c.away > 0 else "falls"
        return (
            f"{way} {_strength(c.dependence)} as {c.parameter} moves away from its median "
            f"{number(c.median)} either way (rank correlation with that distance "
            f"{rho_text(c.away)}; Spearman rho {rho_text(c.rho)} does not show it)"
        )
    assert c.rho is not None
    if c.rho > 0:
        return (
            f"rises {_strength(c.dependence)} with {c.parameter} (Spearman rho {rho_text(c.rho)})"
        )
    return (
        f"falls {_strength(c.dependence)} as {c.parameter} rises (Spearman rho {rho_text(c.rho)})"
    )


def _short(c: Correlation) -> str:
    shape = away_text(c)
    return f"{c.parameter} (rho {rho_text(c.rho)}{', ' + shape if shape else ''})"


def sentence(criterion: str, correlations: Sequence[Correlation]) -> str:
    """The most sensitive parameter in words, e.g. ``TT-1 rises strongly with K (Spearman
    rho 0.82); the other parameters matter little (|rho| < 0.2).``"""
    defined = sorted((c for c in correlations if c.rho is not None), key=lambda c: -c.dependence)
    undefined = [c for c in correlations if c.rho is None]
    if not defined:
        reasons = sorted({c.reason for c in undefined}) or ["no dispersed parameter"]
        return f"{criterion}: the rank correlation is undefined ({'; '.join(reasons)})."
    top, others = defined[0], defined[1:]
    if top.dependence < LITTLE and not others:
        text = (
            f"{criterion} follows {top.parameter} little "
            f"(Spearman rho {rho_text(top.rho)}, |rho| < {LITTLE:g})"
        )
    elif top.dependence < LITTLE:
        text = (
            f"{criterion} follows none of the dispersed parameters: every |rho| < {LITTLE:g} "
            f"(the largest, {rho_text(top.rho)}, with {top.parameter})"
        )
    else:
        text = f"{criterion} {_follows(top)}"
        notable = [c for c in others if c.dependence >= LITTLE]
        little = [c for c in others if c.dependence < LITTLE]
        if notable:
            text += f"; then {', '.join(_short(c) for c in notable)}"
        if len(little) == 1:
            which = little[0].parameter if notable else "the other parameter"
            text += f"; {which} matters little (|rho| < {LITTLE:g})"
        elif little:
            which = "the others" if notable else "the other parameters"
            text += f"; {which} matter little (|rho| < {LITTLE:g})"
    for c in undefined:
        text += f"; rho is undefined for {c.parameter} ({c.reason})"
    return text + "."
