"""Flight conditions in every output: signals.parquet, the recording, the run page, spec.json.

The series are the load calculator's own (its Mach, dynamic pressure and C_h functions),
so q S c C_h is the torque reference the loop used, to rounding; a run that has none
stores NaN in the same columns; spec.json says where each came from.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rerun.chunk import RrdReader

from qualify.cli import main
from qualify.loads import HingeMomentLoad, ProportionalLoad, load_reference
from qualify.loads.atmosphere import temperature_pressure
from qualify.loads.flight import flight_series, flight_sources
from qualify.profiles import RecordedProfile, SineProfile
from qualify.sim.signals import FLIGHT_NAMES
from qualify.sinks.parquet import PROFILE_FILE, read_metadata

ROOT = Path(__file__).resolve().parent.parent
DT = 1e-4


def _log(folder: Path, jitter_s: float = 0.001) -> Path:
    """A 200 Hz telemetry log, jittered: t_s, fin_cmd_deg, mach, alt_ft, alpha_deg, nz_g."""
    t = np.arange(0.0, 0.6001, 0.005)
    t = t + np.random.default_rng(7).uniform(-jitter_s, jitter_s, t.size)
    t[0] = 0.0
    frame = pd.DataFrame(
        {
            "t_s": t,
            "fin_cmd_deg": 4.0 * np.sin(2 * np.pi * 2.0 * t),
            "mach": 0.7 + 0.8 * t,  # through the transonic reversal of the shipped table
            "alt_ft": (3000.0 - 500.0 * t) / 0.3048,
            "alpha_deg": 3.0 * np.cos(3.0 * t),
            "nz_g": 1.0 + t,
        }
    )
    path = folder / "telemetry.csv"
    frame.to_csv(path, index=False, float_format="%.10g")
    return path


MAPPING = {
    "columns": {
        "time": "t_s",
        "command": "fin_cmd_deg",
        "mach": "mach",
        "altitude": "alt_ft",
        "alpha": "alpha_deg",
        "extra": {"load_factor_g": "nz_g"},
    },
    "units": {"time": "s", "command": "deg", "altitude": "ft", "alpha": "deg"},
}
TABLE = {"type": "table", "file": str(ROOT / "tables" / "fin_hinge_moment.csv")}


@pytest.mark.parametrize(
    "load",
    [
        HingeMomentLoad(),
        HingeMomentLoad(coefficients=TABLE),
        HingeMomentLoad(angle_source="measured"),
    ],
    ids=["linear", "table", "measured"],
)
def test_q_S_c_C_h_is_the_torque_reference_of_the_load(tmp_path: Path, load) -> None:
    profile = RecordedProfile(file=_log(tmp_path), **MAPPING).load()
    t = np.arange(0, round(profile.duration_s / DT)) * DT
    measured = np.radians(3.0) * np.sin(5.0 * t)  # any angle the loop measured
    series = flight_series(profile, load, t, measured)
    reference = load_reference(load, profile, t, DT)
    qSc = series["dynamic_pressure_Pa"] * load.fin.area_m2 * load.fin.chord_m
    torque = reference.base[:, 0] + (
        reference.gain[:, 0] * measured if load.angle_source == "measured" else 0.0
    )
    assert np.allclose(qSc * series["hinge_moment_coeff"], torque, rtol=1e-12, atol=1e-12)
    conditions = profile.conditions(t)
    assert np.array_equal(series["mach"], conditions.mach)
    assert np.allclose(series["altitude_m"], 3000.0 - 500.0 * t, atol=0.5)
    _, p = temperature_pressure(series["altitude_m"])
    assert np.allclose(series["dynamic_pressure_Pa"], 0.7 * p * series["mach"] ** 2)
    assert np.all(np.isfinite(np.column_stack(list(series.values()))))


def test_what_a_run_stores_is_what_its_load_used_or_its_file_gave(tmp_path: Path) -> None:
    t = np.linspace(0.0, 0.5, 11)
    recorded = RecordedProfile(file=_log(tmp_path), **MAPPING).load()
    spring = ProportionalLoad()
    series = flight_series(recorded, spring, t)  # the file's flight columns, nothing computed
    assert [n for n in FLIGHT_NAMES if np.isfinite(series[n]).all()] == [
        "mach",
        "altitude_m",
        "alpha_rad",
    ]
    assert all(np.isnan(series[n]).all() for n in ("dynamic_pressure_Pa", "hinge_moment_coeff"))
    sine = SineProfile(flight={"airspeed_m_s": 250.0, "altitude_m": 1000.0})
    assert all(np.isnan(v).all() for v in flight_series(sine, spring, t).values())
    assert all(np.isnan(v).all() for v in flight_series(None, None, t).values())
    constant = flight_series(sine, HingeMomentLoad(), t)
    assert np.allclose(constant["airspeed_m_s"], 250.0) and np.allclose(constant["alpha_rad"], 0)
    sources = flight_sources(sine, HingeMomentLoad())
    assert sources["drive_the_load"] is True
    assert sources["airspeed_m_s"] == {
        "source": "constant",
        "value": 250.0,
        "field": "profile.flight.airspeed_m_s",
    }
    assert sources["mach"]["source"] == "computed"
    assert sources["dynamic_pressure_Pa"]["from"] == "air speed and ISA density at the altitude"
    assert flight_sources(sine, spring) == {"drive_the_load": False} | dict.fromkeys(FLIGHT_NAMES)
    assert flight_sources(None, None) is None


CAMPAIGN = """\
campaign: {name: flight}
simulation: {duration_s: 0.3, storage_rate_Hz: 2000}
logging: {rate_Hz: 1000}
actuator: coupled
profiles:
  log:
    type: recorded
    file: telemetry.csv
    columns: {time: t_s, command: fin_cmd_deg, mach: mach, altitude: alt_ft, alpha: alpha_deg,
              extra: {load_factor_g: nz_g}}
    units: {time: s, command: deg, altitude: ft, alpha: deg}
  sine: {type: sine, amplitude_deg: 3, frequency_Hz: 2}
loads:
  aero: {type: hinge_moment, angle_source: measured}
  spring: {type: proportional, gradient_Nm_per_deg: 5}
controllers: {pid: {type: pid_ff}}
criteria: [{id: TT-1, metric: torque_max_Nm, limit: 50 Nm}]
"""


@pytest.fixture(scope="module")
def campaign_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("flight")
    _log(folder)
    (folder / "flight.yaml").write_text(CAMPAIGN)
    status = main(["run", str(folder / "flight.yaml"), "--out", str(folder / "out"), "--jobs", "1"])
    assert status == 0
    return folder / "out" / "flight"


RUNS = ("log-aero", "log-spring", "sine-aero", "sine-spring")


def test_signals_parquet_has_the_same_flight_columns_in_every_run(campaign_folder: Path) -> None:
    tables = {
        run: pd.read_parquet(campaign_folder / "runs" / run / "signals.parquet") for run in RUNS
    }
    assert len({tuple(table.columns) for table in tables.values()}) == 1
    assert list(tables["sine-spring"].columns[-len(FLIGHT_NAMES) :]) == list(FLIGHT_NAMES)
    stored = {
        run: [n for n in FLIGHT_NAMES if np.isfinite(table[n]).all()]
        for run, table in tables.items()
    }
    assert stored == {
        "log-aero": list(FLIGHT_NAMES),
        "log-spring": ["mach", "altitude_m", "alpha_rad"],
        "sine-aero": list(FLIGHT_NAMES),
        "sine-spring": [],
    }
    assert all(np.isnan(tables["sine-spring"][n]).all() for n in FLIGHT_NAMES)
    meta = read_metadata(campaign_folder / "runs" / "log-aero" / "signals.parquet")
    assert {n: meta["units"][n] for n in FLIGHT_NAMES} == {
        "mach": "1",
        "airspeed_m_s": "m/s",
        "altitude_m": "m",
        "alpha_rad": "rad",
        "dynamic_pressure_Pa": "Pa",
        "hinge_moment_coeff": "1",
    }
    assert set(FLIGHT_NAMES) <= set(meta["descriptions"])
    # the loop's torque reference (measured angle) is q S c C_h of the stored series
    aero = tables["log-aero"]
    qSc = aero.dynamic_pressure_Pa * 0.025 * 0.18
    assert np.allclose(qSc * aero.hinge_moment_coeff, aero.torque_ref_Nm, rtol=1e-9, atol=1e-9)
    assert np.allclose(aero.altitude_m, 3000.0 - 500.0 * aero.time_s, atol=0.5)
    profile = pd.read_parquet(campaign_folder / "runs" / "log-aero" / PROFILE_FILE)
    assert list(profile.columns) == ["time_s", "load_factor_g"]
    assert np.allclose(profile.load_factor_g, 1.0 + profile.time_s, atol=2e-3)
    assert not (campaign_folder / "runs" / "sine-aero" / PROFILE_FILE).exists()


def test_spec_json_says_where_each_flight_condition_came_from(campaign_folder: Path) -> None:
    spec = json.loads((campaign_folder / "runs" / "log-aero" / "spec.json").read_text())
    file = str(campaign_folder.parent.parent / "telemetry.csv")
    flight = spec["flight_conditions"]
    assert flight["drive_the_load"] is True
    assert flight["mach"] == {"source": "file", "file": file, "column": "mach"}
    assert flight["altitude_m"] == {
        "source": "file",
        "file": file,
        "column": "alt_ft",
        "unit": "ft",
    }
    assert flight["alpha_rad"]["column"] == "alpha_deg"
    assert flight["airspeed_m_s"]["source"] == "computed"
    assert "the measured fin angle" in flight["hinge_moment_coeff"]["from"]
    assert spec["profile"]["flight"] == dict.fromkeys(
        ["mach", "airspeed_m_s", "altitude_m", "alpha_deg"]
    )  # no default shown as if it was given
    sine = json.loads((campaign_folder / "runs" / "sine-aero" / "spec.json").read_text())
    assert sine["flight_conditions"]["mach"] == {
        "source": "constant",
        "value": 0.8,
        "field": "profile.flight.mach",
    }
    spring = json.loads((campaign_folder / "runs" / "sine-spring" / "spec.json").read_text())
    assert spring["flight_conditions"]["drive_the_load"] is False
    assert spring["flight_conditions"]["mach"] is None


def _entities(path: Path) -> set[str]:
    reader = RrdReader(path)
    entry = reader.recordings()[0]
    return {c.entity_path for c in reader.stream(store=entry).filter(is_static=False)}


def test_the_recording_and_the_page_show_the_flight_conditions_a_run_has(
    campaign_folder: Path,
) -> None:
    flight = {
        "/flight/mach",
        "/flight/airspeed",
        "/flight/altitude",
        "/flight/alpha",
        "/flight/dynamic_pressure",
        "/flight/hinge_moment_coeff",
    }
    runs = campaign_folder / "runs"
    assert flight | {"/profile/load_factor_g"} <= _entities(runs / "log-aero" / "recording.rrd")
    spring = _entities(runs / "log-spring" / "recording.rrd")
    assert {e for e in spring if e.startswith("/flight")} == {
        "/flight/mach",
        "/flight/altitude",
        "/flight/alpha",
    }
    assert not {e for e in _entities(runs / "sine-spring" / "recording.rrd") if "flight" in e}
    page = (runs / "log-aero" / "index.html").read_text()
    for title in ("Mach number", "altitude", "dynamic pressure", "hinge-moment coefficient"):
        assert f"Flight: {title}" in page
    assert "Flight:" not in (runs / "sine-spring" / "index.html").read_text()
    assert "flight_conditions.mach.column" in page  # the sources, in the run's parameters
    # qualify report renders the page again from the stored files: the same charts
    assert main(["report", str(campaign_folder)]) == 0
    assert "Flight: dynamic pressure" in (runs / "log-aero" / "index.html").read_text()


ONE_HINGE_RUN = """\
campaign: {name: flight}
simulation: {duration_s: 0.1}
actuator: coupled
profiles: {sine: {type: sine, amplitude_deg: 3, frequency_Hz: 2}}
loads: {aero: {type: hinge_moment, angle_source: measured}}
controllers: {pid: {type: pid_ff}}
criteria: [{id: TT-1, metric: torque_max_Nm, limit: 50 Nm}]
"""


def test_a_run_that_fails_after_its_simulation_still_shows_its_flight_conditions(
    tmp_path: Path, monkeypatch
) -> None:
    # an unexpected failure between the simulation and the run's files (here in its frequency
    # response): the run ends in error, keeps its detail, and its page charts the hinge load's
    # flight conditions as a completed run's does
    import importlib

    worker = importlib.import_module("qualify.run.worker")

    def fails(*_):
        raise RuntimeError("after the simulation")

    charted = {}
    monkeypatch.setattr(worker, "frequency_response", fails)
    monkeypatch.setattr(
        worker, "render_run_page", lambda root, name, record, table: charted.update(t=table)
    )
    (tmp_path / "flight.yaml").write_text(ONE_HINGE_RUN)
    argv = ["run", str(tmp_path / "flight.yaml"), "--out", str(tmp_path / "out"), "--jobs", "1"]
    assert main([*argv, "--no-rerun"]) != 0
    (run,) = json.loads((tmp_path / "out" / "flight" / "results.json").read_text())["runs"]
    assert run["verdict"] == "error" and "after the simulation" in run["error"]
    table = charted["t"]
    assert np.allclose(table["mach"], table["mach"].iloc[0]) and table["mach"].iloc[0] > 0
