"""Envelopes: per signal and time bin, the min / p5 / p50 / p95 / max over a campaign's runs.

Computed as the runs finish, in memory that does not grow with the campaign:

- each worker reduces its run to one row of bins per signal
  (:func:`contribution`): the bin's minimum and maximum over every sample, and
  its first sample;
- the campaign process (:class:`EnvelopeAccumulator`) keeps the running
  minimum and maximum of every run's bins (exact: min and max commute, so the
  result is the same in any order), and the first samples of a deterministic
  sample of at most ``envelope_sample_runs`` runs (:func:`qualify.run.keep.ranked_sample`,
  each run in its own slot);
- p5, p50 and p95 are then exact quantiles (``numpy.nanpercentile``, linear
  interpolation) of the sampled runs' first samples: of every run when the
  campaign has no more runs than the sample.

Memory: ``sample x signals x bins`` float64 values (500 runs x 5 signals x
1000 bins = 20 MB for 10 s at 100 Hz), whatever the number of runs.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from qualify.io.files import atomic_write
from qualify.units import DEG_PER_RAD


class EnvelopeSignal(NamedTuple):
    """A signal enveloped: its name (with its SI unit), the column, minus another column,
    and how the report and the recording show it: what it is, its symbol, the unit shown
    and the factor from the SI unit to it."""

    name: str
    column: str
    minus: str | None
    what: str
    symbol: str
    unit: str
    factor: float

    @property
    def label(self) -> str:
        """The symbol and the unit shown, e.g. ``theta_a [deg]``."""
        return f"{self.symbol} [{self.unit}]"


SIGNALS = (
    EnvelopeSignal("torque_load_Nm", "torque_load_Nm", None, "Load torque", "T_L", "Nm", 1.0),
    EnvelopeSignal(
        "torque_error_Nm", "torque_load_Nm", "torque_ref_Nm", "Torque error", "T_L - T_r", "Nm", 1.0
    ),
    EnvelopeSignal(
        "theta_a_rad", "theta_a_rad", None, "Actuator angle", "theta_a", "deg", DEG_PER_RAD
    ),
    EnvelopeSignal(
        "position_error_rad",
        "theta_a_rad",
        "theta_cmd_rad",
        "Position error",
        "theta_a - theta_cmd",
        "deg",
        DEG_PER_RAD,
    ),
    EnvelopeSignal("u_V", "u_V", None, "Controller effort", "u", "V", 1.0),
)
BY_NAME = {s.name: s for s in SIGNALS}
STATISTICS = ("min", "p5", "p50", "p95", "max")
ENVELOPES_FILE = "envelopes.parquet"
STATE_FILE = ".envelopes-state.npz"  # the accumulator while the campaign runs (for --resume)


def enveloped(data: dict) -> bool:
    """Whether a run of this specification data contributes to the envelopes: a simulated
    run does, a run judged on a rig log (``measured``) does not."""
    return not data.get("measured")


def bin_size(control_rate_Hz: float, envelope_rate_Hz: float) -> int:
    """Samples per time bin."""
    return max(1, round(control_rate_Hz / envelope_rate_Hz))


def contribution(signals: pd.DataFrame, every: int) -> np.ndarray:
    """One run's bins: an array (3, signals, bins) of each bin's minimum, maximum and first
    sample (a bin is ``every`` consecutive samples; the last may be shorter)."""
    starts = np.arange(0, len(signals), every)
    out = np.empty((3, len(SIGNALS), starts.size))
    for k, s in enumerate(SIGNALS):
        values = signals[s.column].to_numpy()
        if s.minus is not None:
            values = values - signals[s.minus].to_numpy()
        out[0, k] = np.minimum.reduceat(values, starts)
        out[1, k] = np.maximum.reduceat(values, starts)
        out[2, k] = values[starts]
    return out


class EnvelopeAccumulator:
    """The running envelopes of the runs added so far (see the module's docstring).

    ``sample`` is the run indices whose first samples give the percentiles;
    ``bin_s`` the width of a bin. The result does not depend on the order of
    :meth:`add` calls, nor on a run being added twice.
    """

    def __init__(self, sample: list[int], bin_s: float, code_sha256: str = "") -> None:
        self.code_sha256 = code_sha256  # of the code simulating the runs: a state is of one
        self.slots = {index: slot for slot, index in enumerate(sorted(sample))}
        self.bin_s = bin_s
        self.low = np.full((len(SIGNALS), 0), np.inf)
        self.high = np.full((len(SIGNALS), 0), -np.inf)
        self.first = np.full((len(self.slots), len(SIGNALS), 0), np.nan)
        self.included: dict[int, str] = {}  # run index -> its inputs' SHA-256

    def _grow(self, bins: int) -> None:
        extra = bins - self.low.shape[1]
        if extra > 0:
            s = len(SIGNALS)
            self.low = np.hstack([self.low, np.full((s, extra), np.inf)])
            self.high = np.hstack([self.high, np.full((s, extra), -np.inf)])
            self.first = np.concatenate(
                [self.first, np.full((len(self.slots), s, extra), np.nan)], axis=2
            )

    def add(self, index: int, inputs_sha256: str, bins: np.ndarray) -> None:
        """Take run ``index``'s :func:`contribution`."""
        count = bins.shape[2]
        self._grow(count)
        np.fmin(self.low[:, :count], bins[0], out=self.low[:, :count])
        np.fmax(self.high[:, :count], bins[1], out=self.high[:, :count])
        slot = self.slots.get(index)
        if slot is not None:
            self.first[slot, :, :count] = bins[2]
        self.included[index] = inputs_sha256

    def table(self) -> pd.DataFrame:
        """The envelopes: ``time_s``, ``signal`` and one column per statistic, a row per
        signal and bin (bins no run reached are left out)."""
        bins = self.low.shape[1]
        quantiles = np.full((3, len(SIGNALS), bins), np.nan)
        if self.slots and bins:  # bins: 0 when no run gave signals (all errored or measured)
            with warnings.catch_warnings():  # a bin no sampled run reached: NaN, said once here
                warnings.simplefilter("ignore", RuntimeWarning)
                # the same numbers; nanpercentile goes bin by bin (1 s for 500 x 5000)
                gaps = np.isnan(self.first).any()
                quantile = np.nanpercentile if gaps else np.percentile
                quantiles = quantile(self.first, [5.0, 50.0, 95.0], axis=0)
        frames = []
        for k, s in enumerate(SIGNALS):
            reached = np.isfinite(self.low[k])
            frame = pd.DataFrame(
                {
                    "time_s": np.arange(bins) * self.bin_s,
                    "signal": s.name,
                    "min": self.low[k],
                    "p5": quantiles[0, k],
                    "p50": quantiles[1, k],
                    "p95": quantiles[2, k],
                    "max": self.high[k],
                }
            )
            frames.append(frame[reached])
        return pd.concat(frames, ignore_index=True)

    def save_state(self, path: Path) -> None:
        """Write the accumulator (atomically) so a resumed campaign continues from it."""
        indices = np.array(sorted(self.included), dtype=np.int64)
        arrays = {
            "low": self.low,
            "high": self.high,
            "first": self.first,
            "slots": np.array(sorted(self.slots), dtype=np.int64),
            "indices": indices,
            "inputs": np.array([self.included[i] for i in indices], dtype="U64"),
            "bin_s": np.array(self.bin_s),
            "code": np.array(self.code_sha256),
        }
        atomic_write(path, lambda handle: np.savez(handle, **arrays), durable=False)

    def load_state(self, path: Path, inputs: dict[int, str]) -> None:
        """Continue from a saved state of the same code whose runs still have the inputs they
        had (``inputs``: run index -> SHA-256 now) and the same sample and bins; otherwise
        start afresh."""
        try:
            with np.load(path) as saved:
                same = (
                    str(saved["code"]) == self.code_sha256
                    and list(saved["slots"]) == sorted(self.slots)
                    and float(saved["bin_s"]) == self.bin_s
                    and all(
                        inputs.get(int(i)) == str(sha)
                        for i, sha in zip(saved["indices"], saved["inputs"], strict=True)
                    )
                )
                if same:
                    self.low, self.high, self.first = saved["low"], saved["high"], saved["first"]
                    self.included = {
                        int(i): str(sha)
                        for i, sha in zip(saved["indices"], saved["inputs"], strict=True)
                    }
        except (OSError, ValueError, KeyError):
            pass  # no usable state: the runs not included run again


def write_envelopes(path: Path, table: pd.DataFrame) -> None:
    """``envelopes.parquet`` (atomically)."""
    atomic_write(path, lambda handle: table.to_parquet(handle, index=False))
