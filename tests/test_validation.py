"""One way to name a parameter by its dotted path and to say what is wrong with an input."""

from __future__ import annotations

from pathlib import Path

import pytest

from qualify.campaign.expand import expand
from qualify.campaign.loader import CampaignError, load_campaign
from qualify.errors import ParameterError
from qualify.validation import did_you_mean, get_parameter, set_parameter


def test_did_you_mean_names_the_closest_other_name() -> None:
    assert did_you_mean("stifness", ["stiffness_Nm_per_rad", "damping"]) == (
        " (did you mean 'stiffness_Nm_per_rad'?)"
    )
    assert did_you_mean("stiffness", ["stiffness", "mass"]) == ""  # never the name itself
    assert did_you_mean("xyz", ["stiffness_Nm_per_rad"]) == ""


def test_a_dotted_path_sets_one_parameter_or_says_which_part_does_not_exist() -> None:
    tree = {"shaft": {"stiffness_Nm_per_rad": 1.0}, "mass": 2.0}
    set_parameter(tree, "shaft.stiffness_Nm_per_rad", 3.0)
    assert get_parameter(tree, "shaft.stiffness_Nm_per_rad") == 3.0
    with pytest.raises(ParameterError, match=r"^no parameter group 'shaftt' \(did you mean"):
        set_parameter(tree, "shaftt.stiffness_Nm_per_rad", 1.0)
    with pytest.raises(ParameterError, match=r"^no parameter 'stifness' \(did you mean"):
        get_parameter(tree, "shaft.stifness")
    with pytest.raises(ParameterError, match="'shaft' is a group of parameters"):
        set_parameter(tree, "shaft", 1.0)


def test_a_mapping_updates_a_group_unless_it_names_another_kind() -> None:
    tree = {"friction": {"model": "lugre", "coulomb_Nm": 1.0, "static_Nm": 2.0}}
    set_parameter(tree, "friction", {"static_Nm": 3.0})
    assert tree["friction"] == {"model": "lugre", "coulomb_Nm": 1.0, "static_Nm": 3.0}
    set_parameter(tree, "friction", {"model": "coulomb_viscous", "coulomb_Nm": 0.5})
    assert tree["friction"] == {"model": "coulomb_viscous", "coulomb_Nm": 0.5}
    profile = {"type": "sine", "amplitude_deg": 5.0}
    set_parameter(profile, "type", "step")  # a new kind starts from its own defaults
    assert profile == {"type": "step"}


MATRIX = """\
campaign: {{name: paths}}
simulation: {{duration_s: 0.2}}
actuator: coupled
profiles:
  sine: {{type: sine, amplitude_deg: 3, frequency_Hz: 1, flight: {{altitude_m: 1000}}}}
controllers:
  afsmc: {{type: afsmc}}
criteria:
  - {{id: TT-1, metric: position_max_deg, limit: 1 deg}}
matrix:
  {axis}: {values}
"""


def test_every_part_of_a_run_takes_a_dotted_path_the_same_way(tmp_path: Path) -> None:
    path = tmp_path / "paths.yaml"
    path.write_text(MATRIX.format(axis="profile.flight", values="[{alpha_deg: 2}]"))
    (spec,) = expand(load_campaign(path))
    flight = spec.data["profile"]["flight"]
    assert (flight["altitude_m"], flight["alpha_deg"]) == (1000.0, 2.0)  # as rig.set does
    path.write_text(MATRIX.format(axis="rig.friction", values="[{static_Nm: 3.5}]"))
    (spec,) = expand(load_campaign(path))
    assert spec.data["rig"]["friction"]["static_Nm"] == 3.5


def test_reading_true_unquoted_is_the_true_values_as_quoted(tmp_path: Path) -> None:
    """YAML reads `reading: true` as a boolean: it means the same as `"true"`, for the loader
    and for the JSON Schema editors check against; another boolean is still refused."""
    import json

    import jsonschema
    from ruamel.yaml import YAML

    schema = json.loads((Path(__file__).parent.parent / "schema/campaign.schema.json").read_text())
    validator = jsonschema.Draft202012Validator(schema)
    readings = {}
    for written in ("true", '"true"', "measured", "false"):
        path = tmp_path / "reading.yaml"
        path.write_text(
            MATRIX.format(axis="rig.friction", values="[{static_Nm: 3.5}]").replace(
                "metric: position_max_deg", f"reading: {written}, metric: position_max_deg"
            )
        )
        assert f"reading: {written}" in path.read_text()
        valid = validator.is_valid(YAML(typ="safe").load(path.read_text()))
        if written == "false":
            assert not valid
            with pytest.raises(CampaignError, match="reading"):
                load_campaign(path)
            continue
        assert valid
        (spec,) = expand(load_campaign(path))
        readings[written] = spec.data["criteria"][0]["reading"]
    assert readings == {"true": "true", '"true"': "true", "measured": "measured"}
