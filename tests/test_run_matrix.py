"""The run matrix: loads and a torque reference in one campaign, axes and dispersions that
reach some runs only, criteria that judge some runs, and dispersions checked per draw.

Expected run sets are counted by hand from the campaign texts; each error names the line
of the key it is about."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from qualify.campaign.cost import estimate
from qualify.campaign.expand import expand
from qualify.campaign.loader import CampaignError, load_campaign
from qualify.cli import main

MIXED = """\
campaign: {name: mixed, description: Load tracking and double-ten in one campaign.}
simulation: {duration_s: 0.5}
actuator: coupled
profiles:
  sine: {type: sine, amplitude_deg: 3, frequency_Hz: 2}
  chirp: {type: chirp, amplitude_deg: 2, start_frequency_Hz: 1, end_frequency_Hz: 5}
loads: {spring: {type: proportional, gradient_Nm_per_deg: 8}}
torque_reference: {type: sine, amplitude_Nm: 5, frequency_Hz: 10}
controllers: {afsmc: {type: afsmc}}
matrix:
  torque_reference.frequency_Hz: [5, 20]
  profiles.chirp.end_frequency_Hz: [4, 8]
criteria:
  - {id: TT-1, metric: torque_rms_pct, limit: 5, window: {start_s: 0.2}, applies_to: {load: spring}}
  - {id: DT-A, metric: double_ten_gain_error_pct, limit: 10, window: {start_s: 0.2},
     applies_to: {load: torque_reference}}
  - {id: PT-1, metric: position_max_deg, limit: 1 deg, window: {start_s: 0.2}}
"""


def _write(tmp_path: Path, text: str, name: str = "mixed.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _specs(tmp_path: Path, text: str) -> list:
    return expand(load_campaign(_write(tmp_path, text)))


def test_loads_and_a_torque_reference_share_a_campaign_each_axis_reaching_its_runs(
    tmp_path: Path,
) -> None:
    """sine: 1 spring run + 2 torque-reference runs; chirp: 2 end frequencies x (1 + 2)."""
    specs = _specs(tmp_path, MIXED)
    by_id = {s.id: s for s in specs}
    assert len(specs) == 3 + 2 * 3 == estimate(load_campaign(tmp_path / "mixed.yaml")).runs
    spring = by_id["sine-spring"]
    assert spring.data["load"]["type"] == "proportional"
    assert spring.data["torque_reference"] is None
    assert [k["id"] for k in spring.data["criteria"]] == ["TT-1", "PT-1"]
    sine_20 = by_id["sine-torque_reference-frequency_Hz=20"]
    assert sine_20.data["load"] is None
    assert sine_20.data["torque_reference"]["frequency_Hz"] == 20
    assert [k["id"] for k in sine_20.data["criteria"]] == ["DT-A", "PT-1"]
    chirp = by_id["chirp-torque_reference-frequency_Hz=5-end_frequency_Hz=8"]
    assert chirp.data["profile"]["end_frequency_Hz"] == 8
    assert chirp.parameters == {
        "profile": "chirp",
        "load": "torque_reference",
        "controller": "afsmc",
        "torque_reference.frequency_Hz": 5,
        "profiles.chirp.end_frequency_Hz": 8,
    }
    sines = [s for s in specs if s.parameters["profile"] == "sine"]
    assert all(s.data["profile"]["type"] == "sine" for s in sines)
    assert all("profiles.chirp.end_frequency_Hz" not in s.parameters for s in sines)


def test_a_mixed_campaign_counts_each_criterion_over_the_runs_it_judges(
    tmp_path: Path, capsys
) -> None:
    short = MIXED.replace("profiles.chirp.end_frequency_Hz: [4, 8]", "controller: [afsmc]")
    short = short.replace("  chirp: {type: chirp", "  # chirp: {type: chirp")
    campaign = _write(tmp_path, short)
    out = tmp_path / "out"
    assert main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--no-rerun"]) == 0
    folder = out / "mixed"
    document = json.loads((folder / "results.json").read_text())
    judged = {s["id"]: (s["runs"], s["passed"]) for s in document["statistics"]}
    assert judged == {"TT-1": (1, 1), "DT-A": (2, 2), "PT-1": (3, 3)}
    junit = (folder / "junit.xml").read_text()
    assert len(re.findall(r"<testcase ", junit)) == 1 + 2 + 3
    page = (folder / "index.html").read_text()
    assert "runs: load torque_reference" in page and "runs: load spring" in page
    capsys.readouterr()
    assert main(["judge", str(folder), "--jobs", "1"]) == 0
    assert "0 verdict(s) changed" in capsys.readouterr().out


def _error(tmp_path: Path, text: str) -> str:
    with pytest.raises(CampaignError) as caught:
        expand(load_campaign(_write(tmp_path, text)))
    return str(caught.value)


def _line(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize(
    ("old", "new", "needle", "pattern"),
    [
        (  # double-ten on load-tracking runs
            "     applies_to: {load: torque_reference}}",
            "     }",
            "- {id: DT-A",
            r"criteria\[1\] \(DT-A\): double-ten metrics need a torque_reference, and run "
            r"sine-spring tracks a load; select the runs with applies_to: "
            r"\{load: torque_reference\}",
        ),
        (  # a criterion that judges nothing
            "applies_to: {load: spring}}",
            "applies_to: {load: spring, torque_reference.frequency_Hz: 5}}",
            "- {id: TT-1",
            r"criteria\[0\]\.applies_to: TT-1 judges no run of the matrix",
        ),
        (
            "applies_to: {load: spring}}",
            "applies_to: {lod: spring}}",
            "- {id: TT-1",
            r"criteria\[0\]\.applies_to: no axis 'lod' \(did you mean 'load'\?\)",
        ),
        (
            "applies_to: {load: spring}}",
            "applies_to: {load: sprung}}",
            "- {id: TT-1",
            r"criteria\[0\]\.applies_to\.load: no load named 'sprung' \(did you mean 'spring'",
        ),
        (
            "applies_to: {load: spring}}",
            "applies_to: {torque_reference.frequency_Hz: 7}}",
            "- {id: TT-1",
            r"applies_to\.torque_reference\.frequency_Hz: 7 is not a value of matrix\.",
        ),
        (
            "profiles.chirp.end_frequency_Hz: [4, 8]",
            "profiles.chrip.end_frequency_Hz: [4, 8]",
            "profiles.chrip",
            r"matrix\.profiles\.chrip\.end_frequency_Hz: no profile named 'chrip' \(did you "
            r"mean 'chirp'\?\)",
        ),
        (
            "profiles.chirp.end_frequency_Hz: [4, 8]",
            "profiles.sine.end_frequency_Hz: [4, 8]",
            "profiles.sine.end",
            r"matrix\.profiles\.sine\.end_frequency_Hz: in profile 'sine': no parameter "
            r"'end_frequency_Hz'",
        ),
    ],
)
def test_errors_of_the_run_matrix_name_the_line_of_their_key(
    tmp_path: Path, old: str, new: str, needle: str, pattern: str
) -> None:
    assert old in MIXED
    text = MIXED.replace(old, new)
    message = _error(tmp_path, text)
    assert re.search(pattern, message), message
    assert message.startswith(f"{tmp_path / 'mixed.yaml'}:{_line(text, needle)}: ")


LOADS_ONLY = """\
campaign: {name: loads-only}
simulation: {duration_s: 0.2}
profiles: {sine: {type: sine, amplitude_deg: 3, frequency_Hz: 2}}
loads: {spring: {type: proportional, gradient_Nm_per_deg: 8}}
controllers: {afsmc: {type: afsmc}, pid: {type: pid_ff}}
criteria: [{id: T, metric: torque_rms_Nm, limit: 1}]
matrix:
  controller: [pid]
"""


@pytest.mark.parametrize(
    ("axis", "what"),
    [
        ("torque_reference.frequency_Hz: [5, 20]", "a torque_reference"),
        ("controllers.afsmc.lambda_1_per_s: [50, 60]", "controller 'afsmc'"),
    ],
)
def test_an_axis_that_reaches_no_run_is_refused(tmp_path: Path, axis: str, what: str) -> None:
    text = LOADS_ONLY + f"  {axis}\n"
    message = _error(tmp_path, text)
    key = axis.split(":")[0]
    assert message == (
        f"{tmp_path / 'mixed.yaml'}:{_line(text, key)}: matrix.{key}: "
        f"no run of this campaign has {what}"
    )


MC_FRICTION = """\
campaign: {name: friction-draws}
seed: 4
simulation: {duration_s: 0.2}
actuator: locked
controllers: {ol: {type: open_loop}}
criteria: [{id: E, metric: control_effort_rms_V, limit: 100}]
monte_carlo:
  runs: 40
  dispersions:
    rig.friction.coulomb_Nm: {distribution: uniform, low: 3.05, high: 3.3}
    rig.friction.static_Nm: {distribution: uniform, low: 3.4, high: 3.8}
"""


def test_dispersions_of_a_draw_are_checked_together_on_their_drawn_values(tmp_path) -> None:
    """Every drawn Coulomb torque is above the nominal static 3.0 Nm, every drawn static
    torque above the Coulomb: checked one at a time against the nominal, each run failed."""
    specs = _specs(tmp_path, MC_FRICTION)
    assert len(specs) == 40
    for spec in specs:
        friction = spec.data["rig"]["friction"]
        assert friction["coulomb_Nm"] == spec.parameters["rig.friction.coulomb_Nm"] > 3.0
        assert friction["static_Nm"] == spec.parameters["rig.friction.static_Nm"]


OVERLAP = MC_FRICTION.replace("low: 3.4, high: 3.8", "low: 3.1, high: 3.5")


def test_a_draw_that_breaks_a_constraint_names_its_run_and_values(tmp_path: Path) -> None:
    message = _error(tmp_path, OVERLAP)
    assert message.startswith(f"{tmp_path / 'mixed.yaml'}:{_line(OVERLAP, 'dispersions:')}: ")
    found = re.search(
        r"monte_carlo\.dispersions: run (mc\d{4}) draws rig\.friction\.coulomb_Nm = ([\d.]+), "
        r"rig\.friction\.static_Nm = ([\d.]+): .*static_Nm \(.*\) must be >= coulomb_Nm",
        message,
    )
    assert found, message
    assert float(found.group(3)) < float(found.group(2))
    assert message.endswith("or set monte_carlo.invalid_draws: redraw")


def test_redrawn_draws_all_hold_and_do_not_depend_on_the_run_order(tmp_path: Path) -> None:
    text = OVERLAP.replace("  runs: 40\n", "  runs: 40\n  invalid_draws: redraw\n")
    specs = _specs(tmp_path, text)
    assert len(specs) == 40
    drawn = [
        (s.parameters["rig.friction.coulomb_Nm"], s.parameters["rig.friction.static_Nm"])
        for s in specs
    ]
    assert all(static >= coulomb for coulomb, static in drawn)
    assert len(set(drawn)) == 40
    again = _specs(tmp_path, text)
    assert [s.parameters for s in again] == [s.parameters for s in specs]


NO_PROFILE = """\
campaign: {name: no-profile}
simulation: {duration_s: 0.2}
actuator: ACTUATOR
controllers: {afsmc: {type: afsmc}}
criteria: [{id: T, metric: torque_rms_Nm, limit: 1}]
"""


def test_a_campaign_without_profiles_is_told_what_needs_one(tmp_path: Path, capsys) -> None:
    coupled = _write(tmp_path, NO_PROFILE.replace("ACTUATOR", "prescribed"))
    assert main(["validate", str(coupled)]) == 2
    assert ":3: actuator: the prescribed actuator follows a profile: give at least one " in (
        capsys.readouterr().err
    )
    loads = NO_PROFILE.replace("ACTUATOR", "locked") + "loads: {spring: {type: proportional}}\n"
    assert main(["validate", str(_write(tmp_path, loads))]) == 2
    assert (
        ":6: loads: a load is calculated from the actuator's angle, which follows a profile: "
        "give at least one profile" in capsys.readouterr().err
    )


def test_a_servo_rate_that_does_not_divide_the_control_rate_is_refused_before_running(
    tmp_path: Path,
) -> None:
    """Every run would fail: the 10 kHz servo of the rig in a 5 kHz loop."""
    text = NO_PROFILE.replace("ACTUATOR", "locked").replace(
        "{duration_s: 0.2}", "{duration_s: 0.2, control_rate_Hz: 5000}"
    )
    message = _error(tmp_path, text)
    assert message == (
        f"{tmp_path / 'mixed.yaml'}:2: simulation.control_rate_Hz: run nominal: rig "
        "actuator.servo.sample_rate_Hz: expected an integer divisor of the control rate "
        "5000 Hz, got 10000"
    )


def test_a_run_keeps_its_seed_and_inputs_when_an_axis_grows(tmp_path: Path) -> None:
    """A value added to an axis moves the other runs in the matrix but changes none of them."""
    dispersed = MIXED + (
        "seed: 11\nmonte_carlo:\n  runs: 3\n  dispersions:\n"
        "    rig.shaft.stiffness_Nm_per_rad: {distribution: uniform, spread_pct: 5}\n"
    )
    grown = dispersed.replace("frequency_Hz: [5, 20]", "frequency_Hz: [5, 12, 20]")
    before = {s.id: s for s in _specs(tmp_path, dispersed)}
    after = {s.id: s for s in expand(load_campaign(_write(tmp_path, grown, "grown.yaml")))}
    assert set(before) < set(after)
    moved = [i for i in before if before[i].index != after[i].index]
    assert moved  # the runs after the new value stand elsewhere now
    for run_id, spec in before.items():
        assert (after[run_id].seed, after[run_id].inputs_sha256) == (spec.seed, spec.inputs_sha256)
    assert len({s.seed for s in after.values()}) == len(after)  # every run its own noise
