"""A corpus of malformed campaigns: each gets one clear line naming file, line and field, exit 2,
and leaves no output folder behind."""

from __future__ import annotations

from pathlib import Path

import pytest

from qualify.cli import main

BASE = """\
campaign:
  name: broken
  description: a valid campaign, broken one way per case
seed: 3
simulation: {duration_s: 0.2}
actuator: coupled
profiles:
  sine: {type: sine, amplitude_deg: 3, frequency_Hz: 1}
  rec: {type: recorded, file: ok.csv}
loads:
  spring: {type: proportional, gradient_Nm_per_deg: 10}
controllers:
  afsmc: {type: afsmc}
criteria:
  - {id: TT-1, metric: torque_rms_pct, limit: 1.0}
  - {id: PT-1, metric: position_max_deg, limit: 0.5 deg}
matrix:
  profile: [sine]
"""

# (case id, replace this, by this, expected message pattern: file:line: field: what)
CASES = [
    ("bad-yaml", "seed: 3", "seed: [3", r"broken\.yaml:\d+: invalid YAML"),
    ("tab-yaml", "seed: 3", "seed:\t3\n\t- x", r"broken\.yaml:\d+: invalid YAML"),
    (
        "duplicate-key",
        "seed: 3",
        "seed: 3\nseed: 4",
        r"broken\.yaml:5: invalid YAML: found duplicate key",
    ),
    (
        "unknown-top-key",
        "seed: 3",
        "sead: 3",
        r":4: sead: unknown key 'sead' \(did you mean 'seed'\?\)",
    ),
    (
        "unknown-nested-key",
        "gradient_Nm_per_deg",
        "gradient_nm_per_deg",
        r":11: loads\.spring\.gradient_nm_per_deg: unknown key .*did you mean 'gradient_Nm_per_deg'",
    ),
    (
        "wrong-type",
        "amplitude_deg: 3",
        "amplitude_deg: big",
        r":8: profiles\.sine\.amplitude_deg: .*number.*'big'",
    ),
    (
        "limit-not-number",
        "limit: 1.0}",
        "limit: ten}",
        r":15: criteria\[0\]\.limit: expected a number with unit %, got 'ten'",
    ),
    (
        "limit-wrong-unit",
        "limit: 0.5 deg}",
        "limit: 0.5 Nm}",
        r":16: criteria\[1\]\.limit: expected an angle in deg",
    ),
    (
        "limit-unknown-unit",
        "limit: 0.5 deg}",
        "limit: 0.5 furlong}",
        r":16: criteria\[1\]\.limit: unknown unit 'furlong'",
    ),
    (
        "unknown-metric",
        "metric: torque_rms_pct",
        "metric: torque_rms",
        r":15: criteria\[0\]\.metric: unknown metric 'torque_rms' \(did you mean",
    ),
    (
        "out-of-range",
        "frequency_Hz: 1}",
        "frequency_Hz: -1}",
        r":8: profiles\.sine\.frequency_Hz: .*greater than 0.*-1",
    ),
    ("negative-seed", "seed: 3", "seed: -3", r":4: seed: .*greater than or equal to 0"),
    (
        "profile-without-type",
        "{type: sine, amplitude_deg: 3",
        "{amplitude_deg: 3",
        r":8: profiles\.sine: required key missing: type$",
    ),
    (
        "unknown-controller-type",
        "{type: afsmc}",
        "{type: fuzzy}",
        r":13: controllers\.afsmc: unknown type 'fuzzy'",
    ),
    (
        "missing-criteria",
        "criteria:\n  - {id: TT-1, metric: torque_rms_pct, limit: 1.0}\n  - {id: PT-1, metric: position_max_deg, limit: 0.5 deg}\n",
        "",
        r"broken\.yaml:\d+: criteria: required key missing",
    ),
    (
        "empty-criteria",
        "criteria:\n  - {id: TT-1, metric: torque_rms_pct, limit: 1.0}\n  - {id: PT-1, metric: position_max_deg, limit: 0.5 deg}\n",
        "criteria: []\n",
        r":14: criteria: List should have at least 1 item",
    ),
    ("duplicate-criterion-id", "id: PT-1", "id: TT-1", r"criteria: duplicate id\(s\) TT-1"),
    (
        "empty-matrix-axis",
        "profile: [sine]",
        "profile: []",
        r":18: matrix\.profile: List should have at least 1 item",
    ),
    (
        "matrix-unknown-profile",
        "profile: [sine]",
        "profile: [sine, square]",
        r":18: matrix\.profile: no profile named 'square'",
    ),
    (  # found by the fuzzer: a TypeError (unhashable) from the schema's check
        "matrix-name-that-is-a-mapping",
        "profile: [sine]",
        "profile: [{sine: 1}]",
        r":18: matrix\.profile: expected names of profiles, got \{'sine': 1\}",
    ),
    (
        "matrix-bad-path",
        "profile: [sine]",
        "rig.shaft.stifness: [1, 2]",
        r":18: matrix\.rig\.shaft\.stifness: no parameter 'stifness' \(did you mean",
    ),
    (
        "matrix-bad-controller-path",
        "profile: [sine]",
        "controller.lambda_1: [1, 2]",
        r":18: matrix\.controller\.lambda_1: in controller 'afsmc': no parameter 'lambda_1' "
        r"\(did you mean 'lambda_1_per_s'\?\)$",
    ),
    (
        "matrix-bad-value",
        "profile: [sine]",
        "controller.lambda_1_per_s: [100, -1]",
        r":18: matrix\.controller\.lambda_1_per_s: .*greater than 0 \(got -1\)",
    ),
    (
        "matrix-bad-root",
        "profile: [sine]",
        "gains.kp: [1]",
        r":18: matrix\.gains\.kp: expected profile, load, controller or a parameter path",
    ),
    (
        "missing-profile-file",
        "file: ok.csv",
        "file: missing.csv",
        r":9: profiles\.rec\.file: .*missing\.csv: profile file not found",
    ),
    (
        "profile-file-bad-time",
        "file: ok.csv",
        "file: bad_time.csv",
        r":9: profiles\.rec\.file: .*bad_time\.csv:4: time must increase strictly",
    ),
    (
        "bad-campaign-name",
        "name: broken",
        "name: 'bro ken!'",
        r":2: campaign\.name: String should match pattern",
    ),
    (
        "rig-set-bad",
        "actuator: coupled",
        "actuator: coupled\nrig: {set: {friction.static_Nm: 1.0}}",
        r":7: rig\.set\.friction\.static_Nm: friction: static_Nm \(1\.0\) must be >= coulomb_Nm",
    ),
    (
        "rig-file-missing",
        "actuator: coupled",
        "actuator: coupled\nrig: {from: nowhere.yaml}",
        r":7: rig\.from: rig file not found",
    ),
    (
        "dispersion-incomplete",
        "matrix:",
        "monte_carlo: {runs: 2, dispersions: {rig.shaft.stiffness_Nm_per_rad: {distribution: normal}}}\nmatrix:",
        r":17: monte_carlo\.dispersions\.rig\.shaft\.stiffness_Nm_per_rad: a normal dispersion needs exactly one of sigma, sigma_pct",
    ),
    (  # a dispersion path gets the suggestion a matrix axis and rig.set get
        "dispersion-bad-path",
        "matrix:",
        "monte_carlo: {runs: 2, dispersions: {rig.shaft.stifness: {distribution: normal, sigma: 1}}}\nmatrix:",
        r":17: monte_carlo\.dispersions\.rig\.shaft\.stifness: no parameter 'stifness' "
        r"\(did you mean 'stiffness_Nm_per_rad'\?\)$",
    ),
    (
        "dispersion-bad-load-path",
        "matrix:",
        "monte_carlo: {runs: 2, dispersions: {load.gradient: {distribution: normal, sigma: 1}}}\nmatrix:",
        r":17: monte_carlo\.dispersions\.load\.gradient: no parameter 'gradient' "
        r"\(did you mean 'gradient_Nm_per_deg'\?\)$",
    ),
    (
        "dispersion-not-numeric",
        "matrix:",
        "monte_carlo: {runs: 2, dispersions: {rig.friction.enabled: {distribution: normal, sigma: 1}}}\nmatrix:",
        r":17: monte_carlo\.dispersions\.rig\.friction\.enabled: expected a numeric parameter",
    ),
    (
        "yield-without-monte-carlo",
        "limit: 1.0}",
        "limit: 1.0, min_yield_pct: 99}",
        r"criteria: min_yield_pct needs a monte_carlo section",
    ),
    (
        "double-ten-without-sine",
        "metric: torque_rms_pct, limit: 1.0",
        "metric: double_ten_phase_lag_deg, limit: 10",
        r":15: criteria\[0\]\.metric: double-ten metrics need a torque_reference",
    ),
    (
        "storage-rate",
        "simulation: {duration_s: 0.2}",
        "simulation: {duration_s: 0.2, storage_rate_Hz: 3000}",
        r":5: simulation\.storage_rate_Hz: expected the control rate",
    ),
    (
        "missing-hinge-table",
        "  spring: {type: proportional, gradient_Nm_per_deg: 10}",
        "  spring: {type: hinge_moment, coefficients: {type: table, file: fin.csv}}",
        r":11: loads\.spring\.coefficients\.file: .*fin\.csv: hinge-moment table not found",
    ),
    ("top-level-list", None, "- just\n- a list\n", r"broken\.yaml:1: expected a mapping"),
]


def _write_inputs(folder: Path) -> None:
    rows = "\n".join(f"{0.01 * i:.2f},{i % 3}" for i in range(10))
    (folder / "ok.csv").write_text("time_s,theta_cmd_deg\n" + rows + "\n")
    (folder / "bad_time.csv").write_text("time_s,theta_cmd_deg\n0,0\n0.1,1\n0.1,2\n0.3,0\n")


def test_the_base_campaign_is_valid(tmp_path: Path) -> None:
    _write_inputs(tmp_path)
    (tmp_path / "broken.yaml").write_text(BASE)
    assert main(["validate", str(tmp_path / "broken.yaml")]) == 0


@pytest.mark.parametrize(("case", "old", "new", "pattern"), CASES, ids=[c[0] for c in CASES])
def test_malformed_campaign(
    tmp_path: Path, capsys, case: str, old: str | None, new: str, pattern: str
) -> None:
    _write_inputs(tmp_path)
    text = new if old is None else BASE.replace(old, new, 1)
    assert old is None or old in BASE, f"{case}: the replacement does not apply"
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    capsys.readouterr()
    status = main(["run", str(path), "--out", str(out), "--jobs", "1"])
    err = capsys.readouterr().err
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line, got:\n{err}"
    assert lines[0].startswith(f"qualify: error: {path}:"), lines[0]
    assert __import__("re").search(pattern, lines[0]), lines[0]
    assert "Traceback" not in err
    assert not out.exists(), "an invalid campaign must leave no output behind"


def test_there_are_at_least_twenty_malformed_cases() -> None:
    assert len(CASES) >= 20
