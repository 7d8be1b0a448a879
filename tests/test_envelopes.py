"""Envelopes over a campaign's runs: streaming min/max and sampled exact percentiles,
against numpy.percentile and brute force, in any order, through a save and a resume, and
read back from envelopes.parquet and the campaign's recording."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rerun.chunk import RrdReader

from qualify.cli import main
from qualify.run.keep import ranked_sample
from qualify.sinks.envelopes import (
    ENVELOPES_FILE,
    SIGNALS,
    STATE_FILE,
    EnvelopeAccumulator,
    contribution,
)
from tests.campaign_files import write_small

S = len(SIGNALS)


def _bins(rng: np.random.Generator, count: int) -> np.ndarray:
    low = rng.normal(size=(S, count))
    return np.stack([low, low + rng.uniform(0, 1, size=(S, count)), low + 0.5])


def test_percentiles_of_runs_equal_to_their_index_are_known() -> None:
    """101 runs whose value is their index: p5 = 5, p50 = 50, p95 = 95 exactly (linear
    interpolation between order statistics falls on integers), min 0, max 100."""
    accumulator = EnvelopeAccumulator(list(range(101)), 0.01)
    for index in np.random.default_rng(1).permutation(101):
        value = np.full((3, S, 4), float(index))
        accumulator.add(int(index), "x", value)
    table = accumulator.table()
    assert (table["min"] == 0).all() and (table["max"] == 100).all()
    assert (table["p5"] == 5).all() and (table["p50"] == 50).all() and (table["p95"] == 95).all()


def test_the_envelopes_are_numpy_percentiles_and_extremes_in_any_order() -> None:
    rng = np.random.default_rng(7)
    runs = {i: _bins(rng, 30) for i in range(40)}
    ids = [f"r{i}" for i in range(40)]
    sample = ranked_sample(5, ids, 15, "envelopes")  # percentiles over 15 of the 40 runs
    tables = []
    for order in (list(range(40)), list(rng.permutation(40)), list(range(39, -1, -1))):
        accumulator = EnvelopeAccumulator(sample, 0.01)
        for i in order:
            accumulator.add(int(i), "x", runs[int(i)])
        accumulator.add(int(order[0]), "x", runs[int(order[0])])  # twice: no change
        tables.append(accumulator.table())
    for table in tables[1:]:
        pd.testing.assert_frame_equal(table, tables[0], check_exact=True)
    stacked = np.stack([runs[i] for i in range(40)])  # runs x 3 x signals x bins
    firsts = np.stack([runs[i][2] for i in sample])
    for k, signal in enumerate(SIGNALS):
        rows = tables[0][tables[0].signal == signal.name]
        np.testing.assert_array_equal(rows["min"], stacked[:, 0, k].min(axis=0))
        np.testing.assert_array_equal(rows["max"], stacked[:, 1, k].max(axis=0))
        for q in (5, 50, 95):
            np.testing.assert_allclose(
                rows[f"p{q}"], np.percentile(firsts[:, k], q, axis=0), rtol=0, atol=1e-12
            )


def test_runs_of_different_lengths_and_a_saved_state_give_the_same_envelopes(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(3)
    runs = {i: _bins(rng, 10 + 3 * i) for i in range(8)}  # the later runs last longer
    whole = EnvelopeAccumulator(list(range(8)), 0.1)
    for i, bins in runs.items():
        whole.add(i, f"sha{i}", bins)
    half = EnvelopeAccumulator(list(range(8)), 0.1)
    for i in range(4):
        half.add(i, f"sha{i}", runs[i])
    half.save_state(tmp_path / "state.npz")
    resumed = EnvelopeAccumulator(list(range(8)), 0.1)
    resumed.load_state(tmp_path / "state.npz", {i: f"sha{i}" for i in range(8)})
    assert set(resumed.included) == {0, 1, 2, 3}
    for i in range(4, 8):
        resumed.add(i, f"sha{i}", runs[i])
    pd.testing.assert_frame_equal(resumed.table(), whole.table(), check_exact=True)
    assert len(whole.table()) == S * (10 + 3 * 7)
    # a run simulated from other inputs since: the saved state is not used
    edited = EnvelopeAccumulator(list(range(8)), 0.1)
    edited.load_state(tmp_path / "state.npz", {**{i: f"sha{i}" for i in range(8)}, 2: "new"})
    assert edited.included == {}
    # a state saved under other code (other numbers): not used
    other = EnvelopeAccumulator(list(range(8)), 0.1, "other code")
    other.load_state(tmp_path / "state.npz", {i: f"sha{i}" for i in range(8)})
    assert other.included == {}


def test_a_runs_bins_are_its_samples_extremes_and_first_sample() -> None:
    rng = np.random.default_rng(2)
    n, every = 103, 10
    signals = pd.DataFrame(
        {c: rng.normal(size=n) for c in {s.column for s in SIGNALS} | {s.minus for s in SIGNALS}}
    )
    bins = contribution(signals, every)
    for k, s in enumerate(SIGNALS):
        values = signals[s.column].to_numpy() - (signals[s.minus].to_numpy() if s.minus else 0.0)
        for b in range(11):
            part = values[b * every : (b + 1) * every]
            assert (bins[0, k, b], bins[1, k, b], bins[2, k, b]) == (
                part.min(),
                part.max(),
                part[0],
            )


CAMPAIGN = """\
campaign: {name: spread}
seed: 9
simulation: {duration_s: 0.3}
logging: {rate_Hz: 500}
keep: {envelope_rate_Hz: 100}
actuator: coupled
profiles: {sine: {type: sine, amplitude_deg: 4, frequency_Hz: 2}}
loads: {spring: {type: proportional, gradient_Nm_per_deg: 8}}
controllers: {afsmc: {type: afsmc}}
criteria:
  - {id: TT-2, metric: torque_max_Nm, limit: 0.3 Nm, window: {start_s: 0.1}}
monte_carlo:
  runs: 5
  dispersions:
    rig.shaft.stiffness_Nm_per_rad: {distribution: normal, sigma_pct: 20}
"""


@pytest.fixture(scope="module")
def spread(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("envelopes")
    (folder / "spread.yaml").write_text(CAMPAIGN)
    main(["run", str(folder / "spread.yaml"), "--out", str(folder / "out"), "--jobs", "2"])
    return folder / "out" / "spread"


def test_the_campaign_envelopes_bound_the_stored_signals_of_every_run(spread: Path) -> None:
    """Stored at the control rate, the runs' signals give the envelopes by brute force."""
    table = pd.read_parquet(spread / "envelopes.parquet")
    runs = json.loads((spread / "results.json").read_text())["runs"]
    stored = [pd.read_parquet(spread / "runs" / r["id"] / "signals.parquet") for r in runs]
    every = 100  # 10 kHz control rate, 100 Hz bins
    for s in SIGNALS:
        values = np.stack(
            [f[s.column].to_numpy() - (f[s.minus].to_numpy() if s.minus else 0.0) for f in stored]
        )
        rows = table[table.signal == s.name]
        bins = values.shape[1] // every
        by_bin = values[:, : bins * every].reshape(len(runs), bins, every)
        np.testing.assert_array_equal(rows["min"].to_numpy()[:bins], by_bin.min(axis=(0, 2)))
        np.testing.assert_array_equal(rows["max"].to_numpy()[:bins], by_bin.max(axis=(0, 2)))
        np.testing.assert_allclose(
            rows["p50"].to_numpy()[:bins], np.median(by_bin[:, :, 0], axis=0), rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(rows["time_s"].to_numpy()[:bins], np.arange(bins) / 100)


def test_the_campaign_recording_holds_the_envelopes(spread: Path) -> None:
    table = pd.read_parquet(spread / "envelopes.parquet")
    reader = RrdReader(spread / "spread.rrd")
    (entry,) = reader.recordings()
    logged = {}
    for chunk in reader.stream(store=entry).filter(is_static=False):
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            logged[chunk.entity_path] = np.array(batch.column("Scalars:scalars").to_pylist())
    for signal, factor in zip(SIGNALS, (1.0, 1.0, 180 / np.pi, 180 / np.pi, 1.0), strict=True):
        rows = table[table.signal == signal.name]
        expected = rows[["min", "p5", "p50", "p95", "max"]].to_numpy() * factor
        np.testing.assert_array_equal(logged[f"/envelope/{signal.name}"], expected)


def test_no_run_with_signals_gives_empty_envelopes() -> None:
    """A campaign whose runs all errored, or were all judged on rig logs, has no envelopes:
    an empty table with the columns, not an error."""
    table = EnvelopeAccumulator([0, 1], 0.01).table()
    assert table.empty
    assert list(table.columns) == ["time_s", "signal", "min", "p5", "p50", "p95", "max"]


def test_a_run_whose_bins_could_not_be_made_again_waits_for_the_next_resume(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    """Resumed without the envelopes' saved state, finished runs are simulated again for
    their bins; one that cannot be (here every one) is not counted as held: results.json
    names it, the run warns, the next resume gives it, and the envelopes end as those of
    the campaign run once."""
    import qualify.run.worker as worker

    campaign = write_small(tmp_path, runs=2, duration=0.3)
    argv = ["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"]
    status = main(argv)
    folder = tmp_path / "out" / "small"
    reference = pd.read_parquet(folder / ENVELOPES_FILE)
    (folder / STATE_FILE).unlink()

    def fails(*args, **kwargs):
        raise RuntimeError("no simulation this time")

    with monkeypatch.context() as patched:
        patched.setattr(worker, "simulate", fails)
        capsys.readouterr()
        assert main([*argv, "--resume"]) == status
    assert np.load(folder / STATE_FILE)["indices"].size == 0  # none held
    document = json.loads((folder / "results.json").read_text())
    assert document["envelopes_missing"] == [r["id"] for r in document["runs"]]
    assert "the envelopes miss 4 runs" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == status
    assert np.load(folder / STATE_FILE)["indices"].size == 4
    assert "envelopes_missing" not in json.loads((folder / "results.json").read_text())
    assert "envelopes miss" not in capsys.readouterr().err
    pd.testing.assert_frame_equal(pd.read_parquet(folder / ENVELOPES_FILE), reference)
