"""Measured campaigns: rig logs written by the tests from a simulation of a mismatched rig.

The "rig under test" is the rig model with twice the loading motor's inertia,
2.5 times the torque sensor's noise and a 0.25 Nm offset added to its torque
reading; its logs are written in CSV (time in ms, one sample dropped), NI
TDMS (npTDMS) and ASAM MDF4 (asammdf, each channel at its own time stamps)
with those formats' own libraries. The measured campaign must recover the
metrics computed directly from that simulation, and its model check (the
nominal rig driven by the log) must report the mismatch the nominal rig's own
simulation shows.
"""

from __future__ import annotations

import hashlib
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from markupsafe import escape

from qualify.cli import main
from qualify.control import AdaptiveFuzzySlidingMode
from qualify.loads import ProportionalLoad
from qualify.measured.log import read_log
from qualify.measured.spec import MeasuredSpec
from qualify.profiles import SineProfile
from qualify.profiles.readers import ProfileError
from qualify.rig import Rig
from qualify.sim import Scenario, SimOptions, simulate
from qualify.sim.signals import FLIGHT_NAMES, SIGNAL_NAMES

RATE_HZ = 10_000.0
DURATION_S = 1.0
FREQUENCY_HZ = 2.0
OFFSET_NM = 0.25
DROPPED = 4321  # the sample the CSV logger lost
BENCH = {"loading_motor.inertia_kg_m2": 0.08, "sensors.torque.noise_std_Nm": 0.05}
ROOT = Path(__file__).resolve().parent.parent
AFTER_S = 0.2  # the criteria's window starts here (the controller's transient excluded)


def _simulate(rig: Rig) -> pd.DataFrame:
    scenario = Scenario(
        duration_s=DURATION_S,
        actuator="coupled",
        profile=SineProfile(amplitude_deg=4.0, frequency_Hz=FREQUENCY_HZ),
        load=ProportionalLoad(gradient_Nm_per_deg=2.0),
    )
    return simulate(rig, AdaptiveFuzzySlidingMode(), scenario, SimOptions(seed=5)).signals


@pytest.fixture(scope="module")
def bench() -> pd.DataFrame:
    """The mismatched rig's signals, its torque reading offset as the rig's logger saw it."""
    signals = _simulate(Rig().with_overrides(BENCH))
    signals["torque_meas_Nm"] += OFFSET_NM
    return signals


@pytest.fixture(scope="module")
def nominal() -> pd.DataFrame:
    """The campaign's (nominal) rig on the same command and load."""
    return _simulate(Rig())


def _channels(bench: pd.DataFrame) -> dict[str, np.ndarray]:
    return {
        "Tref": bench.torque_ref_Nm.to_numpy(),
        "Tmeas": bench.torque_meas_Nm.to_numpy(),
        "FinCmd": np.degrees(bench.theta_cmd_rad.to_numpy()),
        "FinPos": np.degrees(bench.theta_a_meas_rad.to_numpy()),
        "Uamp": bench.u_V.to_numpy(),
        "Iq": bench.i_q_meas_A.to_numpy(),
    }


UNITS = {"Tref": "Nm", "Tmeas": "Nm", "FinCmd": "deg", "FinPos": "deg", "Uamp": "V", "Iq": "A"}
COLUMNS = {
    "torque_ref": "Tref",
    "torque": "Tmeas",
    "command": "FinCmd",
    "angle": "FinPos",
    "u": "Uamp",
    "current": "Iq",
}
QUANTITY_UNITS = {q: UNITS[c] for q, c in COLUMNS.items()}


def write_csv(path: Path, bench: pd.DataFrame) -> Path:
    """Time in ms, one sample dropped."""
    frame = pd.DataFrame({"t_ms": bench.time_s.to_numpy() * 1e3, **_channels(bench)})
    frame.drop(index=DROPPED).to_csv(path, index=False, float_format="%.17g")
    return path


def write_tdms(path: Path, bench: pd.DataFrame) -> Path:
    from nptdms import ChannelObject, TdmsWriter

    channels = [ChannelObject("Rig", "Time", bench.time_s.to_numpy(), {"unit_string": "s"})]
    channels += [
        ChannelObject("Rig", name, values, {"unit_string": UNITS[name]})
        for name, values in _channels(bench).items()
    ]
    with TdmsWriter(path) as writer:
        writer.write_segment(channels)
    return path


def write_mdf4(path: Path, bench: pd.DataFrame) -> Path:
    """Each channel in its own group at its own time stamps; the torque without one sample."""
    from asammdf import MDF, Signal

    t = bench.time_s.to_numpy()
    mdf = MDF(version="4.10")
    for name, values in _channels(bench).items():
        keep = np.arange(t.size) != DROPPED if name == "Tmeas" else slice(None)
        mdf.append([Signal(values[keep], t[keep], name=name, unit=UNITS[name])])
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


def write_campaign(folder: Path, log: str, time: str | None, model_check: bool = True) -> Path:
    columns = {**COLUMNS, **({"time": time} if time else {})}
    units = {**QUANTITY_UNITS, **({"time": "ms" if time == "t_ms" else "s"} if time else {})}
    measured = {"file": log, "columns": columns, "units": units, "model_check": model_check}
    if log.endswith(".tdms"):
        measured["tdms"] = {"group": "Rig"}
    document = {
        "campaign": {"name": "bench", "description": "rig logs"},
        "controllers": {"afsmc": {"type": "afsmc"}},
        "measured": {"rig": measured},
        "criteria": [
            {
                "id": "TT-1",
                "metric": "torque_rms_Nm",
                "limit": "1 Nm",
                "window": {"start_s": AFTER_S},
            },
            {
                "id": "PT-1",
                "metric": "position_max_deg",
                "limit": "1 deg",
                "window": {"start_s": AFTER_S},
            },
            {"id": "V-1", "metric": "voltage_limit_time_pct", "limit": "5 %"},
        ],
    }
    path = folder / "bench.yaml"
    path.write_text(json.dumps(document))  # JSON is YAML
    return path


def _run(campaign: Path, out: Path, jobs: int = 1) -> dict:
    status = main(["run", str(campaign), "--out", str(out), "--jobs", str(jobs)])
    assert status == 1  # V-1 needs a channel the logs do not give: an error, never a pass
    return json.loads((out / "bench" / "results.json").read_text())


def _truth(bench: pd.DataFrame) -> dict[str, float]:
    """The criteria's values computed directly from the simulated rig, with numpy."""
    after = bench.time_s.to_numpy() >= AFTER_S
    torque = (bench.torque_meas_Nm - bench.torque_ref_Nm).to_numpy()[after]
    position = (bench.theta_a_meas_rad - bench.theta_cmd_rad).to_numpy()[after]
    return {
        "TT-1": float(np.sqrt(np.mean(torque**2))),
        "PT-1": math.degrees(float(np.max(np.abs(position)))),
    }


def _ratio(t: np.ndarray, output: np.ndarray, reference: np.ndarray) -> complex:
    """output / reference at FREQUENCY_HZ by least squares on a constant, sin and cos."""
    w = 2 * math.pi * FREQUENCY_HZ
    basis = np.column_stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)])
    a = np.linalg.lstsq(basis, output)[0]
    b = np.linalg.lstsq(basis, reference)[0]
    return complex(a[1], a[2]) / complex(b[1], b[2])


@pytest.mark.parametrize(
    ("writer", "name", "time"),
    [
        (write_csv, "log.csv", "t_ms"),
        (write_tdms, "log.tdms", "Time"),
        (write_mdf4, "log.mf4", None),
    ],
)
def test_a_measured_campaign_recovers_the_rigs_metrics_and_the_model_mismatch(
    tmp_path: Path, bench: pd.DataFrame, nominal: pd.DataFrame, writer, name: str, time: str | None
) -> None:
    log = writer(tmp_path / name, bench)
    document = _run(write_campaign(tmp_path, name, time), tmp_path / "out")
    [run] = document["runs"]
    criteria = {c["id"]: c for c in run["criteria"]}
    for key, value in _truth(bench).items():  # the dropped sample is interpolated linearly
        assert criteria[key]["value"] == pytest.approx(value, rel=2e-4), key
        assert criteria[key]["verdict"] == "pass"
    assert criteria["V-1"]["verdict"] == "error"
    assert (
        "voltage_limited" in criteria["V-1"]["message"]
        and "log does not give" in criteria["V-1"]["message"]
    )

    # provenance: the log's name, size and SHA-256, read with hashlib
    [entry] = [f for f in document["inputs"] if f["role"] == "log"]
    assert Path(entry["path"]) == log.resolve()
    assert entry["size"] == log.stat().st_size
    assert entry["sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()
    assert run["measured"]["sha256"] == entry["sha256"]

    # the model check: the nominal rig under the log's command and reference, against the log
    check = run["measured"]["model_check"]
    error = (nominal.torque_meas_Nm - bench.torque_meas_Nm).to_numpy()
    # noise realisations differ (the run has its own seed): their RMS does not
    assert check["torque"]["rms_Nm"] == pytest.approx(np.sqrt(np.mean(error**2)), rel=0.03)
    assert check["torque"]["rms_Nm"] > OFFSET_NM  # the offset is what the model does not have
    [torque] = check["frequency_response"]["torque"]
    [position] = check["frequency_response"]["position"]
    t = bench.time_s.to_numpy()
    assert torque["frequency_Hz"] == pytest.approx(FREQUENCY_HZ, rel=1e-4)
    for response, (measured, reference) in (
        (torque, ("torque_meas_Nm", "torque_ref_Nm")),
        (position, ("theta_a_meas_rad", "theta_cmd_rad")),
    ):
        log_ratio = _ratio(t, bench[measured].to_numpy(), bench[reference].to_numpy())
        model_ratio = _ratio(t, nominal[measured].to_numpy(), nominal[reference].to_numpy())
        assert response["log_gain"] == pytest.approx(abs(log_ratio), abs=2e-4)
        assert response["model_gain"] == pytest.approx(abs(model_ratio), abs=2e-4)
        phase = math.degrees(np.angle(log_ratio)), math.degrees(np.angle(model_ratio))
        assert response["log_phase_deg"] == pytest.approx(phase[0], abs=0.02)
        assert response["model_phase_deg"] == pytest.approx(phase[1], abs=0.02)

    # the same outputs as a simulated run: signal table, junit, recording, pages
    folder = tmp_path / "out" / "bench" / "runs" / run["id"]
    signals = pd.read_parquet(folder / "signals.parquet")
    assert list(signals.columns) == [*SIGNAL_NAMES, *FLIGHT_NAMES]
    assert signals.torque_load_Nm.isna().all() and not signals.torque_meas_Nm.isna().any()
    model = pd.read_parquet(folder / "model.parquet")
    assert len(model) == len(signals) == round(DURATION_S * RATE_HZ)
    assert (folder / "recording.rrd").stat().st_size > 0
    suite = ET.parse(tmp_path / "out" / "bench" / "junit.xml").getroot()
    assert len(suite.findall(".//error")) == 1
    page = (folder / "index.html").read_text()
    assert "Measured: judged on a rig log" in page and entry["sha256"] in page
    assert "T_L model" in page  # the overlay of the model on the log
    cover = (tmp_path / "out" / "bench" / "index.html").read_text()
    assert "Measured: 1 of 1 run(s) judged on rig logs" in cover


def test_judge_keeps_a_missing_channel_an_error_and_jobs_do_not_change_numbers(
    tmp_path: Path, bench: pd.DataFrame
) -> None:
    for i in range(2):
        write_csv(tmp_path / f"log{i}.csv", bench.assign(torque_meas_Nm=bench.torque_meas_Nm + i))
    campaign = write_campaign(tmp_path, "log*.csv", "t_ms", model_check=False)
    one = _run(campaign, tmp_path / "one", jobs=1)
    two = _run(campaign, tmp_path / "two", jobs=2)
    assert [r["id"] for r in one["runs"]] == ["rig-log0", "rig-log1"]
    assert [r["criteria"] for r in one["runs"]] == [r["criteria"] for r in two["runs"]]
    assert main(["judge", str(tmp_path / "one" / "bench"), "--jobs", "1"]) == 1
    judged = json.loads((tmp_path / "one" / "bench" / "results.json").read_text())
    assert [r["criteria"] for r in judged["runs"]] == [r["criteria"] for r in one["runs"]]


# ----------------------------------------------------------------------------- bad logs


def _spec(**more) -> MeasuredSpec:
    return MeasuredSpec(
        file="x.csv",
        columns={"time": "t_s", "command": "cmd_deg", "torque": "T_Nm", "angle": "pos_deg"},
        units={"time": "s", "command": "deg", "torque": "Nm", "angle": "deg"},
        **more,
    )


def _log(path: Path, n: int = 400, **edits) -> Path:
    t = np.arange(n) / 100.0
    rng = np.random.default_rng(1)
    frame = pd.DataFrame(
        {
            "t_s": t,
            "cmd_deg": 3.0 * np.sin(2 * np.pi * t),
            "T_Nm": 10.0 * np.sin(2 * np.pi * t) + rng.normal(0, 0.05, n),
            "pos_deg": 3.0 * np.sin(2 * np.pi * t - 0.1),
        }
    )
    for column, (rows, value) in edits.items():
        frame.loc[rows, column] = value
    frame.to_csv(path, index=False, float_format="%.10g")
    return path


@pytest.mark.parametrize(
    ("edits", "expected"),
    [
        (
            {"t_s": (100, 0.99)},
            r"log.csv:102: time must increase strictly, got 0.99 s after 0.99 s "
            r"\(a repeated time stamp in column 't_s'\)",
        ),
        (
            {"t_s": (100, 0.5)},
            r"log.csv:102: time must increase strictly, got 0.5 s after 0.99 s \(time goes back",
        ),
        (
            {"t_s": (slice(200, None), np.arange(200, 400) / 100.0 + 0.5)},
            r"log.csv:202: gap of 0.51 s in the time of column 't_s'",
        ),
        (
            {"T_Nm": (150, np.nan)},
            r"log.csv:152: column 'T_Nm': not a number \(.*\) at t = 1.5 s; a log with missing",
        ),
        (
            {"T_Nm": (slice(20, 60), 14.0)},
            r"log.csv:22: column 'T_Nm': at its maximum 14 Nm for 41 samples from t = 0.2 s: "
            "a clipped reading",
        ),
        (
            {"pos_deg": (100, 200.0)},
            r"log.csv:102: column 'pos_deg': 200 deg at t = 1 s is more than half a turn",
        ),
    ],
    ids=["repeated", "back", "gap", "nan", "flat-top", "impossible"],
)
def test_a_corrupt_log_is_refused_naming_file_channel_and_time(
    tmp_path: Path, edits: dict, expected: str
) -> None:
    path = _log(tmp_path / "log.csv", **edits)
    with pytest.raises(ProfileError, match=expected):
        read_log(_spec(), path, Rig(), 1000.0)


def test_a_wrong_unit_guess_is_a_warning_naming_the_factor(tmp_path: Path) -> None:
    t = np.arange(400) / 100.0
    path = _log(
        tmp_path / "log.csv", pos_deg=(slice(None), np.radians(3.0 * np.sin(2 * np.pi * t)))
    )
    log = read_log(_spec(), path, Rig(), 1000.0)  # the angle in rad, declared deg
    [warning] = log.warnings
    assert "channel 'pos_deg' spans 0.0175 times the range of 'cmd_deg'" in warning
    assert "57.3" in warning
    big = _log(tmp_path / "big.csv", T_Nm=(slice(None), 1000.0 * np.sin(2 * np.pi * t)))
    [warning] = read_log(_spec(), big, Rig(), 1000.0).warnings
    assert (
        "channel 'T_Nm': 1000 Nm at t = 0.25 s, more than twice what this rig can give" in warning
    )


def test_a_corrupt_log_is_not_judged_and_the_run_names_why(
    tmp_path: Path, bench: pd.DataFrame
) -> None:
    corrupt = bench.copy()
    corrupt.loc[5000, "torque_meas_Nm"] = np.nan
    write_csv(tmp_path / "log.csv", corrupt)
    document = _run(
        write_campaign(tmp_path, "log.csv", "t_ms", model_check=False), tmp_path / "out"
    )
    [run] = document["runs"]
    assert run["verdict"] == "error" and all(c["value"] is None for c in run["criteria"])
    assert f"log.csv:{5000 + 1}: column 'Tmeas': not a number" in run["error"]
    assert "t = 0.5 s" in run["error"]
    assert all("not evaluated" in c["message"] for c in run["criteria"])


def test_validate_says_its_cost_leaves_the_logs_length_out(
    tmp_path: Path, bench: pd.DataFrame, capsys
) -> None:
    write_csv(tmp_path / "log.csv", bench)
    assert main(["validate", str(write_campaign(tmp_path, "log.csv", "t_ms"))]) == 0
    assert "ok, 1 run(s) (1 judged on rig logs, counted without their length: the time " in (
        capsys.readouterr().out
    )


def test_a_logs_warnings_are_on_the_campaign_page(tmp_path: Path, bench: pd.DataFrame) -> None:
    """A reviewer reading the campaign page sees a log's implausible values, not only its
    run's page."""
    scaled = bench.copy()
    scaled["torque_meas_Nm"] *= 1000.0  # kNm logged as Nm, say
    write_csv(tmp_path / "log.csv", scaled)
    document = _run(
        write_campaign(tmp_path, "log.csv", "t_ms", model_check=False), tmp_path / "out"
    )
    [run] = document["runs"]
    warnings = run["measured"]["warnings"]
    assert any("more than twice what this rig can give" in w for w in warnings)
    page = (tmp_path / "out" / "bench" / "index.html").read_text()
    assert 'id="log-warnings-note"' in page and 'id="log-warnings"' in page
    assert f'<a href="runs/{run["id"]}/index.html">{run["id"]}</a></td><td>' in page
    assert str(escape("; ".join(warnings))) in page  # as Jinja escapes it


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"units": {"time": "s", "command": "rad", "torque": "Nm", "angle": "deg"}},
            "units.command: rad, but column 'cmd_deg' is named in deg",
        ),
        (
            {"units": {"time": "s", "command": "deg", "torque": "Nm"}},
            "units.angle: required: the unit of column 'pos_deg'",
        ),
        ({"model_check": True}, "model_check: the model is driven by the log's torque reference"),
    ],
)
def test_mapping_errors_name_the_field(change: dict, message: str) -> None:
    arguments = {
        "file": "x.csv",
        "columns": {"time": "t_s", "command": "cmd_deg", "torque": "T_Nm", "angle": "pos_deg"},
        "units": {"time": "s", "command": "deg", "torque": "Nm", "angle": "deg"},
        **change,
    }
    with pytest.raises(ValueError, match=message):
        MeasuredSpec(**arguments)


def test_a_glob_that_matches_nothing_is_exit_2(tmp_path: Path, capsys) -> None:
    campaign = write_campaign(tmp_path, "logs/*.csv", "t_ms")
    assert main(["validate", str(campaign)]) == 2
    assert "measured.rig.file: no file matches 'logs/*.csv'" in capsys.readouterr().err


def test_a_mapped_column_no_log_has_is_exit_2_one_some_logs_lack_is_their_runs_error(
    tmp_path: Path, bench: pd.DataFrame, capsys
) -> None:
    """A typo in the mapping is the campaign's mistake (refused at validate, with the line and
    the columns the logs have); a column missing from one log of a glob is that run's error."""
    (tmp_path / "logs").mkdir()
    for name in ("a", "b"):
        write_csv(tmp_path / "logs" / f"{name}.csv", bench)
    campaign = write_campaign(tmp_path, "logs/*.csv", "t_ms", model_check=False)
    typo = tmp_path / "typo.yaml"
    typo.write_text(campaign.read_text().replace('"torque": "Tmeas"', '"torque": "Tmeasured"'))
    capsys.readouterr()
    assert main(["validate", str(typo)]) == 2
    err = capsys.readouterr().err
    assert "measured.rig.columns.torque: no log of 'logs/*.csv' has a column 'Tmeasured'" in err
    assert "(did you mean 'Tmeas'?)" in err and "Traceback" not in err
    frame = pd.read_csv(tmp_path / "logs" / "b.csv")
    frame.drop(columns="Tmeas").to_csv(tmp_path / "logs" / "b.csv", index=False)
    assert main(["validate", str(campaign)]) == 0
    status = main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1"])
    assert status == 1
    runs = {
        r["id"]: r for r in json.loads((tmp_path / "out/bench/results.json").read_text())["runs"]
    }
    assert runs["rig-a"].get("error") is None and "no column 'Tmeas'" in runs["rig-b"]["error"]


def test_a_measured_run_keeps_its_detail_under_a_policy_that_keeps_nothing_else(
    tmp_path: Path,
) -> None:
    """The shipped bench campaign with `keep` set to keep no run's detail: the log's run
    still keeps its signals, model check, page and recording, and says why."""
    text = (ROOT / "campaigns" / "measured_bench.yaml").read_text()
    text = text.replace("../rigs/seed_rig.yaml", str(ROOT / "rigs" / "seed_rig.yaml"))
    text = text.replace("../logs/bench_chirp.csv", str(ROOT / "logs" / "bench_chirp.csv"))
    campaign = tmp_path / "kept.yaml"
    campaign.write_text(text + "keep: {all_up_to: 0, worst: 0, sample: 0, failed: false}\n")
    assert main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1"]) == 0
    folder = tmp_path / "out" / "measured-bench"
    document = json.loads((folder / "results.json").read_text())
    (run,) = document["runs"]
    assert document["kept"]["runs"] == {run["id"]: ["measured"]}
    assert run["detail"] == "full"
    for name in ("signals.parquet", "model.parquet", "index.html", "recording.rrd"):
        assert (folder / "runs" / run["id"] / name).is_file(), name


def test_resuming_a_measured_campaign_simulates_nothing_for_the_envelopes(
    tmp_path: Path, monkeypatch
) -> None:
    """A run judged on a rig log gives no envelopes (they are the simulated runs'): resumed
    without the envelopes' saved state (a campaign killed before it saved one), it is not
    simulated again to give them."""
    import qualify.run.worker as worker
    from qualify.sinks.envelopes import STATE_FILE

    text = (ROOT / "campaigns" / "measured_bench.yaml").read_text()
    text = text.replace("../rigs/seed_rig.yaml", str(ROOT / "rigs" / "seed_rig.yaml"))
    text = text.replace("../logs/bench_chirp.csv", str(ROOT / "logs" / "bench_chirp.csv"))
    campaign = tmp_path / "bench.yaml"
    campaign.write_text(text)
    argv = ["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"]
    assert main(argv) == 0
    (tmp_path / "out" / "measured-bench" / STATE_FILE).unlink()
    asked = []
    monkeypatch.setattr(worker, "envelope_only", lambda spec: asked.append(spec["index"]))
    assert main([*argv, "--resume"]) == 0
    assert asked == []
