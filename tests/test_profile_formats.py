"""Recorded profiles from the files engineers have: CSV dialects, Parquet, TDMS and MDF4.

Each format's file is written by that format's own library (pandas / pyarrow, npTDMS,
asammdf) into tmp_path and read back against the known signal it holds; the column
mapping, the units and every error a file or a mapping can cause are checked on the way.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from pydantic import ValidationError

from qualify.campaign.loader import CampaignError, load_campaign
from qualify.profiles import ProfileError, RecordedProfile

FEET, KNOT = 0.3048, 1852.0 / 3600.0
RATE_HZ = 200.0


def _known(duration_s: float = 4.0, jitter_s: float = 0.0, seed: int = 3) -> dict[str, np.ndarray]:
    """A 200 Hz flight log of smooth known signals, its time stamps jittered by up to jitter_s."""
    t = np.arange(0.0, duration_s + 1e-9, 1.0 / RATE_HZ)
    t = t + np.random.default_rng(seed).uniform(-jitter_s, jitter_s, t.size)
    t[0] = 0.0
    return {
        "t": t,
        "command_deg": 5.0 * np.sin(2 * np.pi * 0.8 * t),
        "mach": 1.2 + 0.1 * t,
        "altitude_m": 4000.0 + 250.0 * t,
        "alpha_deg": 2.0 * np.sin(0.5 * t),
    }


def _command_deg(t: np.ndarray) -> np.ndarray:
    return 5.0 * np.sin(2 * np.pi * 0.8 * t)


def _check_against_known(profile: RecordedProfile, atol_deg: float = 1e-4) -> None:
    """The resampled command, Mach, altitude and alpha against the functions sampled."""
    fine = np.linspace(0.2, profile.duration_s - 0.2, 5001)
    angle, rate, _ = profile.command(fine)
    assert np.allclose(np.degrees(angle), _command_deg(fine), atol=atol_deg)
    w = 2 * np.pi * 0.8
    assert np.allclose(np.degrees(rate), 5.0 * w * np.cos(w * fine), atol=200 * atol_deg)
    conditions = profile.conditions(fine)
    assert np.allclose(conditions.mach, 1.2 + 0.1 * fine, atol=1e-6)
    assert np.allclose(conditions.altitude_m, 4000.0 + 250.0 * fine, atol=1e-3)
    assert np.allclose(np.degrees(conditions.alpha_rad), 2.0 * np.sin(0.5 * fine), atol=1e-5)


def _telemetry_csv(path: Path, jitter_s: float = 0.0012) -> Path:
    """The issue's 200 Hz telemetry log: t_s, fin_cmd_deg, mach, altitude_m, alpha_deg."""
    k = _known(jitter_s=jitter_s)
    pd.DataFrame(
        {
            "t_s": k["t"],
            "fin_cmd_deg": k["command_deg"],
            "mach": k["mach"],
            "altitude_m": k["altitude_m"],
            "alpha_deg": k["alpha_deg"],
        }
    ).to_csv(path, index=False, float_format="%.9g")
    return path


TELEMETRY_MAPPING = {
    "columns": {
        "time": "t_s",
        "command": "fin_cmd_deg",
        "mach": "mach",
        "altitude": "altitude_m",
        "alpha": "alpha_deg",
    },
    "units": {"time": "s", "command": "deg", "altitude": "m", "alpha": "deg"},
}


def test_the_telemetry_log_with_jittered_time_stamps_reads_through_a_mapping(
    tmp_path: Path,
) -> None:
    path = _telemetry_csv(tmp_path / "telemetry.csv")
    profile = RecordedProfile(file=path, **TELEMETRY_MAPPING).load()
    _check_against_known(profile, atol_deg=2e-3)
    assert profile.file_channels() == {
        "mach": ("mach", ""),
        "altitude": ("altitude_m", "m"),
        "alpha": ("alpha_deg", "deg"),
    }
    sources = profile.sources()
    assert sources["mach"] == {"source": "file", "file": str(path), "column": "mach"}
    assert sources["altitude_m"]["column"] == "altitude_m"
    assert sources["airspeed_m_s"]["source"] == "computed"


def test_a_european_csv_with_preamble_comments_and_a_units_row(tmp_path: Path) -> None:
    k = _known()
    lines = [
        "Logger XY-200, firmware 3.1",
        "exported 2026-12-01",
        "# flight 17",
        "Zeit;Ruder;Hoehe",
    ]
    lines.append("ms;deg;ft")
    for i, t in enumerate(k["t"]):
        if i == 100:
            lines.append("# a comment in the middle")
            lines.append("")
        row = [f"{t * 1e3:.6f}", f"{k['command_deg'][i]:.9f}", f"{k['altitude_m'][i] / FEET:.6f}"]
        lines.append(";".join(cell.replace(".", ",") for cell in row))
    path = tmp_path / "flug.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    profile = RecordedProfile(
        file=path,
        csv={"delimiter": ";", "decimal": ",", "skip_lines": 2, "units_row": True},
        columns={"time": "Zeit", "command": "Ruder", "altitude": "Hoehe"},
        units={"time": "ms", "command": "deg", "altitude": "ft"},
    ).load()
    fine = np.linspace(0.2, 3.8, 1001)
    assert np.allclose(np.degrees(profile.command(fine)[0]), _command_deg(fine), atol=1e-4)
    assert np.allclose(profile.conditions(fine).altitude_m, 4000.0 + 250.0 * fine, atol=1e-3)
    assert profile.conditions(fine).mach[0] == pytest.approx(0.8)  # the default: no speed given
    assert profile.sources()["mach"]["source"] == "default"
    # the line numbers of messages count every line of the file
    text = path.read_text().replace(";0,000000000;", ";x;", 1)  # the first data row
    path.write_text(text)
    with pytest.raises(ProfileError, match=r"flug\.csv:6: column 'Ruder': .* got 'x'"):
        RecordedProfile(
            file=path,
            csv={"delimiter": ";", "decimal": ",", "skip_lines": 2, "units_row": True},
            columns={"time": "Zeit", "command": "Ruder", "altitude": "Hoehe"},
            units={"time": "ms", "command": "deg", "altitude": "ft"},
        ).load()


def test_a_tab_separated_file_with_a_byte_order_mark(tmp_path: Path) -> None:
    k = _known()
    frame = pd.DataFrame({"time_s": k["t"], "theta_cmd_deg": k["command_deg"]})
    path = tmp_path / "log.tsv"
    frame.to_csv(path, sep="\t", index=False, encoding="utf-8-sig")  # Excel's byte-order mark
    profile = RecordedProfile(file=path, csv={"delimiter": "\t"}).load()  # the default names
    fine = np.linspace(0.2, 3.8, 101)
    assert np.allclose(np.degrees(profile.command(fine)[0]), _command_deg(fine), atol=1e-4)


@pytest.mark.parametrize("writer", ["pyarrow", "pandas"])
def test_parquet_with_feet_and_knots(tmp_path: Path, writer: str) -> None:
    k = _known()
    speed_m_s = 300.0 + 10.0 * k["t"]
    columns = {
        "timestamp_us": (k["t"] * 1e6).astype(np.int64),  # integers: a logger's microseconds
        "delta_c_rad": np.radians(k["command_deg"]),
        "tas_kt": speed_m_s / KNOT,
        "alt_ft": k["altitude_m"] / FEET,
        "aoa": np.radians(k["alpha_deg"]),
        "nz_g": 1.0 + 0.1 * k["t"],
    }
    path = tmp_path / "log.parquet"
    if writer == "pyarrow":
        pq.write_table(pa.table(columns), path)
    else:
        pd.DataFrame(columns).to_parquet(path)
    profile = RecordedProfile(
        file=path,
        columns={
            "time": "timestamp_us",
            "command": "delta_c_rad",
            "airspeed": "tas_kt",
            "altitude": "alt_ft",
            "alpha": "aoa",
            "extra": {"load_factor_g": "nz_g"},
        },
        units={"time": "us", "command": "rad", "airspeed": "kt", "altitude": "ft", "alpha": "rad"},
    ).load()
    fine = np.linspace(0.2, 3.8, 1001)
    conditions = profile.conditions(fine)
    assert conditions.mach is None
    assert np.allclose(conditions.airspeed_m_s, 300.0 + 10.0 * fine, atol=1e-6)
    assert np.allclose(conditions.altitude_m, 4000.0 + 250.0 * fine, atol=1e-6)
    assert np.allclose(np.degrees(profile.command(fine)[0]), _command_deg(fine), atol=1e-4)
    assert np.allclose(profile.extra(fine)["load_factor_g"], 1.0 + 0.1 * fine)
    assert profile.sources()["mach"]["source"] == "computed"


def test_parquet_with_the_default_names(tmp_path: Path) -> None:
    k = _known()
    path = tmp_path / "log.pq"
    frame = {"time_s": k["t"], "theta_cmd_deg": k["command_deg"], "mach": k["mach"]}
    frame |= {"altitude_m": k["altitude_m"], "alpha_deg": k["alpha_deg"]}
    pq.write_table(pa.table(frame), path)
    _check_against_known(RecordedProfile(file=path).load())


def _write_tdms(path: Path, k: dict[str, np.ndarray], waveform: bool = False) -> Path:
    from nptdms import ChannelObject, TdmsWriter

    def channel(group: str, name: str, data: np.ndarray, unit: str | None = None):
        properties = {"unit_string": unit} if unit else {}
        if waveform:
            properties |= {"wf_increment": 1.0 / RATE_HZ, "wf_start_offset": 0.0}
        return ChannelObject(group, name, data, properties=properties)

    flight = [
        channel("Flight", "Fin command", k["command_deg"], "deg"),
        channel("Flight", "Mach", k["mach"]),
        channel("Flight", "Altitude", k["altitude_m"] / FEET, "ft"),
        channel("Flight", "AoA", k["alpha_deg"], "°"),
    ]
    if not waveform:
        flight.insert(0, channel("Flight", "Time", k["t"], "s"))
    with TdmsWriter(path) as writer:
        writer.write_segment([*flight, channel("Housekeeping", "Battery", k["t"] * 0 + 28.0, "V")])
    return path


TDMS_MAPPING = {
    "tdms": {"group": "Flight"},
    "columns": {"command": "Fin command", "mach": "Mach", "altitude": "Altitude", "alpha": "AoA"},
    "units": {"command": "deg", "altitude": "ft", "alpha": "deg"},
}


def test_tdms_with_a_time_channel(tmp_path: Path) -> None:
    path = _write_tdms(tmp_path / "flight.tdms", _known())
    mapping = {**TDMS_MAPPING, "columns": {**TDMS_MAPPING["columns"], "time": "Time"}}
    profile = RecordedProfile(
        file=path,
        units={**TDMS_MAPPING["units"], "time": "s"},
        **{k: v for k, v in mapping.items() if k != "units"},
    ).load()
    _check_against_known(profile)


def test_tdms_with_waveform_timing(tmp_path: Path) -> None:
    path = _write_tdms(tmp_path / "flight.tdms", _known(), waveform=True)
    _check_against_known(RecordedProfile(file=path, **TDMS_MAPPING).load())


def test_mdf4_channels_at_their_own_rates(tmp_path: Path) -> None:
    from asammdf import MDF, Signal

    k = _known()
    slow = slice(None, None, 4)  # the flight conditions at 50 Hz, the command at 200 Hz
    mdf = MDF(version="4.10")
    mdf.append([Signal(k["command_deg"], k["t"], name="FinCmd", unit="deg")])
    mdf.append(
        [
            Signal(k["mach"][slow], k["t"][slow], name="Mach"),
            Signal(k["altitude_m"][slow], k["t"][slow], name="Alt", unit="m"),
            Signal(k["alpha_deg"][slow], k["t"][slow], name="Alpha", unit="deg"),
        ]
    )
    path = tmp_path / "flight.mf4"
    mdf.save(path, overwrite=True)
    mdf.close()
    profile = RecordedProfile(
        file=path,
        columns={"command": "FinCmd", "mach": "Mach", "altitude": "Alt", "alpha": "Alpha"},
        units={"command": "deg", "altitude": "m", "alpha": "deg"},
    ).load()
    _check_against_known(profile)


def _mdf(path: Path, signals: list[tuple[str, np.ndarray, np.ndarray, str]]) -> Path:
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    for name, t, values, unit in signals:
        mdf.append([Signal(values, t, name=name, unit=unit)])
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


# ----------------------------------------------------------------------------- errors


def _csv(tmp_path: Path, text: str, name: str = "p.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


LOG = "t_s,fin_cmd_deg,alt_ft\n0,0,1000\n0.1,1,1001\n0.2,2,1002\n0.3,1,1003\n0.4,0,1004\n"
MAP = {
    "columns": {"time": "t_s", "command": "fin_cmd_deg", "altitude": "alt_ft"},
    "units": {"time": "s", "command": "deg", "altitude": "ft"},
}


@pytest.mark.parametrize(
    ("text", "fields", "message"),
    [
        (  # a mapped column the file lacks: the file, the column asked for, those present
            LOG,
            {"columns": {**MAP["columns"], "command": "fin_cmd"}},
            r"p\.csv: columns\.command: no column 'fin_cmd' in the file \(did you mean "
            r"'fin_cmd_deg'\?\); its columns: 't_s', 'fin_cmd_deg', 'alt_ft'",
        ),
        (
            LOG,
            {"columns": {**MAP["columns"], "extra": {"nz_g": "nz"}}},
            r"p\.csv: columns\.extra\.nz_g: no column 'nz'",
        ),
        (  # a repeated time stamp: the line and the time
            LOG.replace("0.2,2", "0.1,2"),
            {},
            r"p\.csv:4: time must increase strictly, got 0\.1 s after 0\.1 s "
            r"\(a repeated time stamp in column 't_s'\)",
        ),
        (
            LOG.replace("0.2,2", "0.05,2"),
            {},
            r"p\.csv:4: time must increase strictly, got 0\.05 s after 0\.1 s \(time goes back",
        ),
        (  # implausible after the unit conversion: file, column, time
            LOG.replace("0.3,1,1003", "0.3,1,400000"),
            {},
            r"p\.csv:5: column 'alt_ft': 400000 is outside \[-3280\.84, 328084\] ft at "
            r"t = 0\.3 s, what a flight record can hold",
        ),
        (
            LOG.replace("0.3,1,1003", "0.3,1,"),
            {},
            r"p\.csv:5: column 'alt_ft': expected a finite number, got ''",
        ),
        (
            LOG.replace("0.3,1,1003", "0.3,1,1003,7"),
            {},
            r"p\.csv:5: 4 fields, the header row has 3",
        ),
        (  # a constant for what the file gives would be ignored
            LOG,
            {"flight": {"altitude_m": 2000}},
            r"p\.csv: flight\.altitude_m: the file gives altitude \(column 'alt_ft'\)",
        ),
        (
            LOG,
            {"csv": {"delimiter": ";"}},
            r"p\.csv:1: one column 't_s,fin_cmd_deg,alt_ft'.* separated by ';' \(csv\.delimiter\)",
        ),
        ("# only a comment\n", {}, r"p\.csv: no header row"),
    ],
)
def test_file_errors_name_the_file_and_the_row(
    tmp_path: Path, text: str, fields: dict, message: str
) -> None:
    with pytest.raises(ProfileError, match=message):
        RecordedProfile(file=_csv(tmp_path, text), **{**MAP, **fields}).load()


def test_without_a_mapping_a_missing_default_column_points_at_the_mapping(tmp_path: Path) -> None:
    with pytest.raises(
        ProfileError,
        match=r"missing column time_s or time_ms \(its columns: 't_s', 'fin_cmd_deg', 'alt_ft'\); "
        r"name the file's own columns in `columns:`",
    ):
        RecordedProfile(file=_csv(tmp_path, LOG)).load()


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"units": {**MAP["units"], "altitude": "km"}}, r"units\.altitude\n.*'m' or 'ft'"),
        ({"units": {"time": "s", "command": "deg"}}, r"altitude: required: the unit of column"),
        (
            {"units": {**MAP["units"], "command": "rad"}},
            r"command: rad, but column 'fin_cmd_deg' is named in deg",
        ),
        ({"units": {**MAP["units"], "alpha": "deg"}}, r"alpha: no column is mapped to alpha"),
        ({"columns": None}, r"units go with columns"),
        ({"columns": {"command": "fin_cmd_deg"}, "units": {"command": "deg"}}, r"time: required"),
        ({"columns": {**MAP["columns"], "mach": "m", "airspeed": "v"}}, r"only one of mach"),
        ({"csv": {"delimiter": ",", "decimal": ","}}, r"delimiter and decimal are both ','"),
        ({"tdms": {"group": "x"}}, r"TDMS options, but the file is CSV"),
        ({"file": "log.dat"}, r"cannot tell the format of 'log\.dat' from its suffix"),
        ({"flight": {"mach": 1, "airspeed_m_s": 300}}, r"only one of mach and airspeed_m_s"),
    ],
)
def test_mapping_errors_are_schema_errors(fields: dict, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        RecordedProfile(**{"file": "log.csv", **MAP, **fields})


def test_an_mdf4_channel_that_misses_part_of_the_record(tmp_path: Path) -> None:
    t = np.arange(0.0, 2.0, 0.01)
    path = _mdf(
        tmp_path / "f.mf4",
        [("Cmd", t, np.sin(t), "deg"), ("Mach", t[t > 1.0], 1.0 + 0 * t[t > 1.0], "")],
    )
    with pytest.raises(
        ProfileError, match=r"channel 'Mach' covers 1\.01 to 1\.99 s, the command 0"
    ):
        RecordedProfile(
            file=path, columns={"command": "Cmd", "mach": "Mach"}, units={"command": "deg"}
        ).load()


def test_an_mdf4_channel_whose_unit_contradicts_the_mapping(tmp_path: Path) -> None:
    t = np.arange(0.0, 2.0, 0.01)
    path = _mdf(tmp_path / "f.mf4", [("Cmd", t, np.sin(t), "rad")])
    with pytest.raises(
        ProfileError, match=r"channel 'Cmd': the file gives its unit as 'rad', the campaign 'deg'"
    ):
        RecordedProfile(file=path, columns={"command": "Cmd"}, units={"command": "deg"}).load()


def test_an_mdf4_channel_name_in_two_groups_and_time_going_back(tmp_path: Path) -> None:
    t = np.arange(0.0, 2.0, 0.01)
    path = _mdf(tmp_path / "f.mf4", [("Cmd", t, np.sin(t), "deg"), ("Cmd", t, np.cos(t), "deg")])
    with pytest.raises(ProfileError, match=r"channel 'Cmd' is in 2 channel groups \(0, 1\)"):
        RecordedProfile(file=path, columns={"command": "Cmd"}, units={"command": "deg"}).load()
    back = t.copy()
    back[50] = back[48]
    path = _mdf(tmp_path / "g.mf4", [("Cmd", back, np.sin(t), "deg")])
    with pytest.raises(
        ProfileError, match=r"g\.mf4: sample 51: time must increase strictly, got 0\.48 s after"
    ):
        RecordedProfile(file=path, columns={"command": "Cmd"}, units={"command": "deg"}).load()


def test_tdms_groups_and_channels_are_named_in_errors(tmp_path: Path) -> None:
    path = _write_tdms(tmp_path / "flight.tdms", _known(), waveform=True)
    mapping = {k: v for k, v in TDMS_MAPPING.items() if k != "tdms"}
    with pytest.raises(ProfileError, match=r"2 channel groups \('Flight', 'Housekeeping'\)"):
        RecordedProfile(file=path, **mapping).load()
    with pytest.raises(ProfileError, match=r"no channel group 'flight'; its groups: 'Flight'"):
        RecordedProfile(file=path, tdms={"group": "flight"}, **mapping).load()
    wrong = {**TDMS_MAPPING, "units": {**TDMS_MAPPING["units"], "altitude": "m"}}
    with pytest.raises(ProfileError, match=r"'Altitude': the file gives its unit as 'ft'"):
        RecordedProfile(file=path, **wrong).load()
    timed = _write_tdms(tmp_path / "timed.tdms", _known())
    with pytest.raises(ProfileError, match=r"'Fin command' has no time stamps of its own"):
        RecordedProfile(file=timed, **TDMS_MAPPING).load()


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("x.parquet", b"not parquet at all", r"x\.parquet: not a Parquet profile file"),
        ("x.tdms", b"not tdms at all", r"x\.tdms: not a TDMS profile file"),
        ("x.mf4", b"not mdf at all", r"x\.mf4: not an MDF4 profile file"),
        ("x.csv", b"\xff\xfe\x00", r"x\.csv: not a UTF-8 text file"),
        ("x.csv", b"", r"x\.csv: empty"),
    ],
)
def test_a_file_of_another_kind_is_named(
    tmp_path: Path, name: str, content: bytes, message: str
) -> None:
    (tmp_path / name).write_bytes(content)
    with pytest.raises(ProfileError, match=message):
        RecordedProfile(file=tmp_path / name).load()


def test_campaign_errors_point_at_the_line(tmp_path: Path) -> None:
    _telemetry_csv(tmp_path / "telemetry.csv")
    campaign = """\
campaign: {name: telemetry}
actuator: coupled
profiles:
  flight_log:
    type: recorded
    file: telemetry.csv
    columns: {time: t_s, command: fin_cmd_deg, mach: mach, altitude: altitude_m, alpha: alpha_deg}
    units: {time: s, command: deg, altitude: m, alpha: deg}
loads: {aero: {type: hinge_moment}}
controllers: {afsmc: {type: afsmc}}
criteria: [{id: TT-1, metric: torque_rms_pct, limit: 5}]
"""
    path = tmp_path / "c.yaml"
    path.write_text(campaign)
    load_campaign(path)
    path.write_text(campaign.replace("altitude: m,", "altitude: km,"))
    with pytest.raises(CampaignError, match=r"c\.yaml:8: profiles\.flight_log\.units\.altitude: "):
        load_campaign(path)
    path.write_text(campaign.replace("command: fin_cmd_deg", "command: fin_cmd"))
    with pytest.raises(
        CampaignError,
        match=r"c\.yaml:6: profiles\.flight_log\.file: .*telemetry\.csv: columns\.command: "
        r"no column 'fin_cmd' in the file \(did you mean 'fin_cmd_deg'\?\)",
    ):
        load_campaign(path)


def test_a_run_lasts_the_whole_control_periods_of_a_jittered_record(tmp_path: Path) -> None:
    from qualify.control import OpenLoop
    from qualify.rig import Rig
    from qualify.sim import Scenario, SimOptions, simulate

    path = _csv(tmp_path, "time_s,theta_cmd_deg\n0,0\n0.1004,1\n0.1996,2\n0.30037,1\n")
    profile = RecordedProfile(file=path).load()
    assert profile.duration_s == pytest.approx(0.30037)
    scenario = Scenario(actuator="locked", profile=profile)
    signals = simulate(Rig(), OpenLoop(), scenario, SimOptions(control_rate_Hz=10_000)).signals
    assert len(signals) == 3003  # 0.3003 s: the last partial period of the record left out
