"""Rerun recordings read back: signals against the stored signals, blueprint, ids, the campaign file."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rerun.chunk import RrdReader

from qualify.cli import main
from qualify.sinks.decimation import mark_extremes
from qualify.sinks.parquet import read_run_signals
from qualify.sinks.recording import (
    RecordingOptions,
    entity_rows,
    logged_groups,
    write_run_recording,
)

CAMPAIGN = """\
campaign: {name: logged}
seed: 5
simulation: {duration_s: 0.6}
logging: {rate_Hz: 1000}
actuator: coupled
profiles: {sine: {type: sine, amplitude_deg: 4, frequency_Hz: 2}}
loads: {spring: {type: proportional, gradient_Nm_per_deg: 8}}
controllers: {afsmc: {type: afsmc}, pid: {type: pid_ff}}
criteria:
  - {id: TT-2, metric: torque_max_Nm, limit: 0.5 Nm, window: {start_s: 0.1}}
  - {id: PT-2, metric: position_max_deg, limit: 0.01 deg, window: {start_s: 0.1}}
"""


@pytest.fixture(scope="module")
def campaign_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("recordings")
    (folder / "logged.yaml").write_text(CAMPAIGN)
    main(["run", str(folder / "logged.yaml"), "--out", str(folder / "out"), "--jobs", "2"])
    return folder / "out" / "logged"


def _series(path: Path, recording_id: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """entity -> (time [ns], values: rows x series) of one recording, sorted by time."""
    reader = RrdReader(path)
    entry = next(e for e in reader.recordings() if e.recording_id == recording_id)
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in reader.stream(store=entry).filter(is_static=False):
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        t = batch.column("time").to_numpy().astype("int64")
        v = np.array(batch.column("Scalars:scalars").to_pylist())
        parts.setdefault(chunk.entity_path, []).append((t, v))
    out = {}
    for entity, pieces in parts.items():
        t = np.concatenate([p[0] for p in pieces])
        v = np.concatenate([p[1] for p in pieces])
        order = np.argsort(t, kind="stable")
        out[entity] = (t[order], v[order])
    return out


def test_every_logged_signal_round_trips_against_the_stored_signals(campaign_folder: Path) -> None:
    run = "afsmc"
    # control rate; the controller's diagnostics from controller.parquet
    signals = read_run_signals(campaign_folder / "runs" / run)
    logged = _series(campaign_folder / "runs" / run / "recording.rrd", run)
    groups = logged_groups(list(signals.columns))
    assert len(groups["/controller"]) == 2 + 4  # u, u applied and the AFSMC's diagnostics
    assert set(groups) <= set(logged)  # and the limit lines
    checked = 0
    for entity, series in groups.items():
        t, rows = logged[entity]
        index = np.round(t / 1e5).astype(int)  # 10 kHz grid
        assert rows.shape == (t.size, len(series)), entity
        for column, one in enumerate(series):
            full = one.values(signals)
            assert np.array_equal(rows[:, column], full[index]), one.label  # bit-exact samples
            assert full.max() in rows[:, column] and full.min() in rows[:, column], one.label
            checked += 1
        # 1 kHz buckets over 0.6 s: at least one row and at most each series' two extremes
        assert 0.9 * 1000 * 0.6 <= t.size <= 2 * len(series) * 1000 * 0.6 + 2, entity
    assert checked >= 20


def test_minmax_decimation_keeps_each_buckets_extremes() -> None:
    values = np.sin(np.linspace(0, 20, 1001)) + np.where(np.arange(1001) == 517, 5.0, 0.0)
    logged = np.zeros(values.size, dtype=bool)
    mark_extremes(values, 20, logged)
    keep = np.flatnonzero(logged)
    assert 517 in keep and keep.size <= 2 * (1001 // 20 + 1)
    for start in range(0, values.size, 20):
        bucket = values[start : start + 20]
        assert start + np.argmin(bucket) in keep and start + np.argmax(bucket) in keep


@pytest.mark.parametrize("size", [1, 79, 80, 1001, 10_007])
def test_minmax_decimation_keeps_exactly_the_first_extremes(size: int) -> None:
    # quantised noise: many ties, which must resolve to the first sample like numpy's argmin
    values = np.round(np.random.default_rng(size).normal(size=size) * 3) / 3
    logged = np.zeros(size, dtype=bool)
    mark_extremes(values, 20, logged)
    expected = set()
    for start in range(0, size, 20):
        bucket = values[start : start + 20]
        expected |= {start + int(np.argmin(bucket)), start + int(np.argmax(bucket))}
    assert set(np.flatnonzero(logged)) == expected


@pytest.mark.parametrize("size", [1, 20, 5119, 5121, 12_345])
@pytest.mark.parametrize("bucket", [2, 7, 20])
def test_entity_rows_keep_the_union_of_every_series_first_extremes(size: int, bucket: int) -> None:
    """Against numpy: bucket by bucket, each series' first argmin and argmax (ties many),
    a difference series among them; blocks of buckets must not show at their edges."""
    table = np.round(np.random.default_rng(size + bucket).normal(size=(5, size)) * 3) / 3
    columns, minus, factors = np.array([0, 1, 3]), np.array([-1, 2, -1]), np.array([2.0, 0.5, 1.0])
    series = [table[0], table[1] - table[2], table[3]]
    if bucket <= 2:
        expected = np.arange(size)
    else:
        marked = set()
        for values in series:
            for start in range(0, size, bucket):
                part = values[start : start + bucket]
                marked |= {start + int(np.argmin(part)), start + int(np.argmax(part))}
        expected = np.array(sorted(marked))
    keep, shown = entity_rows(table, columns, minus, factors, bucket)
    assert np.array_equal(keep, expected)
    assert np.array_equal(shown, np.column_stack([v[expected] for v in series]) * factors)


def test_recordings_carry_ids_properties_blueprint_and_markers(campaign_folder: Path) -> None:
    document = json.loads((campaign_folder / "results.json").read_text())
    reader = RrdReader(campaign_folder / "logged.rrd")
    recordings = reader.recordings()
    # one copy of each run: the campaign's file holds its layout and envelopes, no run
    assert [(e.recording_id, e.application_id) for e in recordings] == [
        ("envelopes", "qualify-logged")
    ]
    assert [b.application_id for b in reader.blueprints()] == ["qualify-logged"]
    for run in document["runs"]:
        single = RrdReader(campaign_folder / "runs" / run["id"] / "recording.rrd")
        entry = single.recordings()[0]
        assert entry.recording_id == run["id"] and not single.blueprints()
        static = {
            c.entity_path: c.to_record_batch()
            for c in single.stream(store=entry).filter(is_static=True)
        }
        properties = static["/__properties/run"]
        assert properties.column("verdict").to_pylist()[0] == [run["verdict"]]
        assert "/meta/specification" in static and "/meta/run" in static
        markers = [
            c.to_record_batch()
            for c in single.stream(store=entry).filter(content="/criteria", is_static=False)
        ]
        times = sorted(t for b in markers for t in b.column("time").to_numpy().astype("int64"))
        worst = sorted(round(c["time_s"] * 1e9) for c in run["criteria"] if c["time_s"] is not None)
        assert times == worst


def view_names(path: Path) -> set[str]:
    """The display names of the views in the blueprint of a file."""
    reader = RrdReader(path)
    names = set()
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            if "ViewBlueprint:display_name" in batch.schema.names:
                for value in batch.column("ViewBlueprint:display_name").to_pylist():
                    names.update(value or [])
    return names


def test_the_campaign_blueprint_file_lays_out_what_the_runs_log(campaign_folder: Path) -> None:
    layout = campaign_folder / "logged.rbl"
    reader = RrdReader(layout)
    assert not reader.recordings()
    assert [b.application_id for b in reader.blueprints()] == ["qualify-logged"]
    expected = {"Torque tracking", "Torque error and limits", "Position tracking", "Run"}
    assert expected <= view_names(layout)
    assert view_names(campaign_folder / "logged.rrd") == view_names(layout)


def local_links(page: Path) -> set[Path]:
    """The files a page links to (no anchors, no URLs with a scheme)."""
    return {
        (page.parent / link).resolve() for link in re.findall(r'href="([^"#:]+)"', page.read_text())
    }


def test_run_pages_link_the_run_recording_and_the_campaign_layout(campaign_folder: Path) -> None:
    pages = sorted((campaign_folder / "runs").glob("*/index.html"))
    assert pages
    for page in pages:
        links = local_links(page)
        assert (page.parent / "recording.rrd").resolve() in links
        assert (campaign_folder / "logged.rbl").resolve() in links
        assert all(link.exists() for link in links), [str(x) for x in links if not x.exists()]


def test_run_pages_of_an_output_without_layout_file_link_only_what_exists(
    campaign_folder: Path, tmp_path: Path
) -> None:
    """Outputs written before the layout file existed re-render without a dead link."""
    folder = tmp_path / "logged"
    shutil.copytree(campaign_folder, folder)
    (folder / "logged.rbl").unlink()
    assert main(["report", str(folder)]) == 0
    for page in sorted((folder / "runs").glob("*/index.html")):
        links = local_links(page)
        assert (page.parent / "recording.rrd").resolve() in links
        assert all(link.exists() for link in links), [str(x) for x in links if not x.exists()]


def test_rerun_verifies_the_campaign_file(campaign_folder: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "rerun_cli", "rrd", "verify", str(campaign_folder / "logged.rrd")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr[-2000:]


def test_a_campaign_without_logging_still_gives_results(tmp_path: Path) -> None:
    (tmp_path / "quiet.yaml").write_text(
        CAMPAIGN.replace("logging: {rate_Hz: 1000}", "logging: {rerun: false}")
    )
    main(["run", str(tmp_path / "quiet.yaml"), "--out", str(tmp_path / "a"), "--jobs", "1"])
    (tmp_path / "loud.yaml").write_text(CAMPAIGN)
    main(
        [
            "run",
            str(tmp_path / "loud.yaml"),
            "--out",
            str(tmp_path / "b"),
            "--jobs",
            "1",
            "--no-rerun",
        ]
    )
    for folder in (tmp_path / "a" / "logged", tmp_path / "b" / "logged"):
        assert (folder / "results.json").is_file()
        assert not list(folder.rglob("*.rrd"))


def test_view_without_a_recording_is_a_clear_error(tmp_path: Path, capsys) -> None:
    (tmp_path / "quiet.yaml").write_text(
        CAMPAIGN.replace("logging: {rate_Hz: 1000}", "logging: {rerun: false}")
    )
    main(["run", str(tmp_path / "quiet.yaml"), "--out", str(tmp_path / "out"), "--jobs", "1"])
    capsys.readouterr()
    assert main(["view", str(tmp_path / "out" / "logged")]) == 2
    assert "no Rerun recording" in capsys.readouterr().err


def test_view_of_a_run_opens_its_recording_with_the_campaign_layout(
    campaign_folder: Path, monkeypatch
) -> None:
    opened = []

    def viewer(executable: str, argv: list[str]) -> None:
        opened.append(argv)
        raise SystemExit(0)  # stands in for the viewer's process replacing this one

    monkeypatch.setattr(os, "execv", viewer)
    monkeypatch.setenv("DISPLAY", ":0")
    run = json.loads((campaign_folder / "results.json").read_text())["runs"][0]["id"]
    for arguments in (["view", str(campaign_folder), "--run", run], ["view", str(campaign_folder)]):
        with pytest.raises(SystemExit):
            main(arguments)
    files = [[Path(a) for a in argv[3:]] for argv in opened]
    run_file = campaign_folder / "runs" / run / "recording.rrd"
    runs = sorted((campaign_folder / "runs").glob("*/recording.rrd"), key=str)
    assert len(runs) == 2  # the campaign's file holds no copy of them: the viewer opens them too
    assert files == [
        [run_file, campaign_folder / "logged.rbl"],
        [campaign_folder / "logged.rrd", *runs],
    ]
    assert all(path.is_file() for paths in files for path in paths)


def test_a_worker_releases_each_recording_it_writes(campaign_folder: Path, tmp_path: Path) -> None:
    """Threads and memory of the SDK's streams must not pile up over a campaign's runs."""
    run = json.loads((campaign_folder / "results.json").read_text())["runs"][0]
    run_dir = campaign_folder / "runs" / run["id"]
    signals = pd.read_parquet(run_dir / "signals.parquet")
    spec = json.loads((run_dir / "spec.json").read_text())

    def write(index: int, table: pd.DataFrame = signals) -> None:
        write_run_recording(
            tmp_path / f"again-{index}" / "recording.rrd",
            "qualify-logged",
            {**run, "id": f"again-{index}"},
            spec,
            table,
            1000.0,
            RecordingOptions(),
        )

    def threads() -> int:
        return len(os.listdir("/proc/self/task"))

    write(0)
    before = threads()
    for index in range(1, 6):
        write(index)
    assert threads() == before
    for index in range(6, 9):  # one that fails half-way releases its stream as well
        with pytest.raises(KeyError):
            write(index, signals.drop(columns=["torque_load_Nm"]))
    write(9)
    assert threads() == before
    reader = RrdReader(tmp_path / "again-5" / "recording.rrd")
    assert reader.recordings()[0].recording_id == "again-5"


def test_the_campaign_file_is_hashed_as_it_is_written(campaign_folder: Path) -> None:
    document = json.loads((campaign_folder / "results.json").read_text())
    entry = document["recording"]
    path = campaign_folder / entry["file"]
    assert entry["size"] == path.stat().st_size > 0
    assert entry["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    manifest = (campaign_folder / "manifest.html").read_text()
    assert entry["sha256"] in manifest


def test_workers_forked_while_this_process_holds_a_stream_still_record(tmp_path: Path) -> None:
    import rerun as rr

    with rr.RecordingStream("someone-else", recording_id="live") as live:
        live.save(str(tmp_path / "live.rrd"))
        live.log("/x", rr.TextLog("kept open while the campaign runs"))
        (tmp_path / "logged.yaml").write_text(CAMPAIGN)
        main(["run", str(tmp_path / "logged.yaml"), "--out", str(tmp_path / "out"), "--jobs", "2"])
    folder = tmp_path / "out" / "logged"
    runs = json.loads((folder / "results.json").read_text())["runs"]
    assert all("recording_error" not in r for r in runs)
    for r in runs:
        (entry,) = RrdReader(folder / "runs" / r["id"] / "recording.rrd").recordings()
        assert entry.recording_id == r["id"]
    assert [e.recording_id for e in RrdReader(folder / "logged.rrd").recordings()] == ["envelopes"]
