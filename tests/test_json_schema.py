"""The campaign JSON Schema as editors and validators read it (issue 19, deliverable 8): every
property described, ``$schema`` and ``$id``, kinds selected by their ``type``, unit strings
with a pattern, and the schema rejecting exactly what ``qualify validate`` rejects on every
shipped and malformed campaign of the tests, but for the rules a schema cannot state, listed
here one by one."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match
from ruamel.yaml import YAML

from qualify.cli import main
from tests import test_campaign_errors as errors
from tests import test_hostile_inputs as hostile
from tests import test_run_matrix as run_matrix
from tests.campaign_files import SHIPPED, write_small

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = json.loads((ROOT / "schema" / "campaign.schema.json").read_text())
VALIDATOR = Draft202012Validator(SCHEMA)
# keywords whose subschemas are conditions or constraints on properties declared (and
# described) beside them, not declarations of their own
CONDITIONS = ("if", "then", "else", "not")


def _declared(node: Any, where: str = "#") -> Iterator[tuple[str, dict[str, Any], Any]]:
    """(where, property schema, the object schema declaring it) for every declared property."""
    if isinstance(node, dict):
        for name, prop in (node.get("properties") or {}).items():
            yield f"{where}/properties/{name}", prop, node
        for key, value in node.items():
            if key not in CONDITIONS:
                yield from _declared(value, f"{where}/{key}")
    elif isinstance(node, list):
        for i, item in enumerate(node):
            yield from _declared(item, f"{where}/{i}")


def test_every_property_has_a_description() -> None:
    declared = list(_declared(SCHEMA))
    assert len(declared) > 200
    missing = [where for where, prop, _ in declared if not prop.get("description", "").strip()]
    assert not missing, f"{len(missing)} properties without a description:\n" + "\n".join(missing)


def _conditions(node: Any, inside: dict[str, Any] | None = None) -> Iterator[tuple[str, Any]]:
    """(property, the object schema it constrains) for every property named in a condition."""
    if isinstance(node, dict):
        here = node if "properties" in node else inside
        for key, value in node.items():
            if key in CONDITIONS and here is not None:
                for name in _named(value):
                    yield name, here
            yield from _conditions(value, here)
    elif isinstance(node, list):
        for item in node:
            yield from _conditions(item, inside)


def _named(node: Any) -> Iterator[str]:
    """The properties a condition names at its own level (not inside nested objects)."""
    if isinstance(node, dict):
        yield from node.get("properties", {})
        yield from node.get("required", [])
        for key in ("anyOf", "oneOf", "allOf", "not"):
            value = node.get(key, [])
            for sub in value if isinstance(value, list) else [value]:
                yield from _named(sub)


def test_conditions_name_only_declared_properties() -> None:
    """A rule (``if``/``then``/``not``) constrains properties its object declares and
    describes: a misspelt key in a rule would silently never apply."""
    for name, schema in _conditions(SCHEMA):
        assert name in schema["properties"], (name, sorted(schema["properties"]))


def test_the_schema_is_draft_2020_12_with_an_id() -> None:
    from qualify import __version__

    Draft202012Validator.check_schema(SCHEMA)
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert SCHEMA["$id"] == f"https://qualify.invalid/schema/{__version__}/campaign.schema.json"
    assert SCHEMA["$id"] in (ROOT / "docs" / "campaigns.md").read_text()
    assert "discriminator" not in json.dumps(SCHEMA)  # OpenAPI's, which validators ignore


VALID = {
    "campaign": {"name": "c"},
    "profiles": {"sine": {"type": "sine"}},
    "controllers": {"afsmc": {"type": "afsmc"}},
    "criteria": [{"id": "TT-1", "metric": "torque_rms_Nm", "limit": 1}],
}


def _error(**edit: Any) -> tuple[list[Any], str, str]:
    """The error a validator reports first (best_match) for VALID with ``edit``."""
    found = best_match(VALIDATOR.iter_errors({**VALID, **edit}))
    assert found is not None, edit
    return list(found.absolute_path), found.validator, found.message


@pytest.mark.parametrize(
    ("edit", "path", "keyword"),
    [
        # the kind the file names is the one checked, and only it
        (
            {"profiles": {"s": {"type": "sine", "duration_s": -3}}},
            ["duration_s"],
            "exclusiveMinimum",
        ),
        ({"profiles": {"s": {"type": "manoeuvre", "waypoints": 3}}}, ["waypoints"], "type"),
        ({"profiles": {"s": {"type": "sine", "ramp_s": 1}}}, [], "additionalProperties"),
        ({"profiles": {"s": {"duration_s": 3}}}, [], "required"),
        ({"profiles": {"s": {"type": "square"}}}, ["type"], "enum"),
        ({"profiles": {"s": 3}}, [], "type"),
        (
            {"controllers": {"c": {"type": "smc", "lambda_1_per_s": 0}}},
            ["lambda_1_per_s"],
            "exclusiveMinimum",
        ),
        (
            {"loads": {"h": {"type": "hinge_moment", "coefficients": {"C_h0": 1}}}},
            ["coefficients"],
            "required",
        ),
        (
            {
                "loads": {
                    "h": {"type": "hinge_moment", "coefficients": {"type": "linear", "C_h0": "a"}}
                }
            },
            ["coefficients", "C_h0"],
            "type",
        ),
    ],
)
def test_a_validator_reports_the_error_of_the_kind_the_file_names(
    edit: dict[str, Any], path: list[Any], keyword: str
) -> None:
    section = next(iter(edit))
    name = next(iter(edit[section]))
    where, validator, message = _error(**edit)
    assert (where, validator) == ([section, name, *path], keyword), message


def test_a_kind_needs_its_type_in_a_file_but_not_in_python() -> None:
    from qualify.profiles import SineProfile

    assert SineProfile(frequency_Hz=1).type == "sine"
    for kind in ("SineProfile", "ProportionalLoad", "AdaptiveFuzzySlidingMode", "HingeTable"):
        definition = SCHEMA["$defs"][kind]
        assert "type" in definition["required"]
        assert "const" in definition["properties"]["type"]
        assert "default" not in definition["properties"]["type"]
    # the one kind that is no choice keeps its default
    assert "required" not in SCHEMA["$defs"]["SineTorqueReference"]


@pytest.mark.parametrize(
    ("metric", "limit", "valid"),
    [
        ("position_max_deg", "0.5 deg", True),
        ("position_max_deg", " 2e-3rad ", True),
        ("position_max_deg", "-.5 mrad", True),
        ("position_max_deg", 0.5, True),
        ("torque_rms_pct", "1 %", True),
        ("torque_rms_pct", "1 pct", True),
        ("position_max_deg", "0.5 Nm", False),  # a unit of another kind
        ("position_max_deg", "0.5 furlong", False),
        ("position_max_deg", "0.5", False),  # a string needs its unit
        ("position_max_deg", "deg", False),
        ("position_max_deg", "\u0663 deg", False),  # ASCII digits only
        ("position_max_deg", True, False),
        ("position_max_deg", None, False),
    ],
)
def test_limits_are_numbers_or_numbers_with_a_unit_of_the_metrics_kind(
    tmp_path: Path, metric: str, limit: Any, valid: bool
) -> None:
    document = {**VALID, "criteria": [{"id": "C", "metric": metric, "limit": limit}]}
    assert VALIDATOR.is_valid(document) is valid
    path = tmp_path / "c.yaml"
    path.write_text(json.dumps(document))  # JSON is YAML
    assert (main(["validate", str(path)]) == 0) is valid


# --- the schema and qualify validate agree -----------------------------------------------------

Maker = Callable[[Path], Path]


def _text(text: str, prepare: Callable[[Path], None] | None = None) -> Maker:
    def make(folder: Path) -> Path:
        if prepare is not None:
            prepare(folder)
        path = folder / "c.yaml"
        path.write_text(text)
        return path

    return make


def _shipped(source: Path) -> Maker:
    return lambda folder: source


BASE = errors.BASE
# cases of this file: what the schema says about kinds, units, variants and sections
MORE = {
    "limit-true": BASE.replace("limit: 1.0}", "limit: true}"),
    "limit-a-number-in-a-string": BASE.replace("limit: 1.0}", "limit: '1.0'}"),
    "negative-duration": BASE.replace(
        "{type: sine, amplitude_deg: 3", "{type: sine, duration_s: -1"
    ),
    "key-of-another-kind": BASE.replace("{type: sine, amplitude_deg: 3", "{type: sine, ramp_s: 3"),
    "controller-without-type": BASE.replace("{type: afsmc}", "{lambda_1_per_s: 100}"),
    "coefficients-without-type": BASE.replace(
        "{type: proportional, gradient_Nm_per_deg: 10}",
        "{type: hinge_moment, coefficients: {C_h0: 0.1}}",
    ),
    "hinge-moment-linear": BASE.replace(
        "{type: proportional, gradient_Nm_per_deg: 10}",
        "{type: hinge_moment, coefficients: {type: linear, C_h0: 0.1}}",
    ),
    "torque-reference-without-type": BASE.replace(
        "actuator: coupled", "actuator: coupled\ntorque_reference: {amplitude_Nm: 5}"
    ),
    "load-named-torque-reference": BASE.replace("  spring: {", "  torque_reference: {").replace(
        "actuator: coupled", "actuator: coupled\ntorque_reference: {amplitude_Nm: 5}"
    ),
    "two-speeds": BASE.replace(
        "frequency_Hz: 1}", "frequency_Hz: 1, flight: {mach: 0.5, airspeed_m_s: 100}}"
    ),
    "one-speed-and-a-null": BASE.replace(
        "frequency_Hz: 1}", "frequency_Hz: 1, flight: {mach: null, airspeed_m_s: 100}}"
    ),
    "recorded-two-speeds": BASE.replace(
        "file: ok.csv}", "file: ok.csv, flight: {mach: 0.5, airspeed_m_s: 100}}"
    ),
    "columns-two-speeds": BASE.replace(
        "file: ok.csv}",
        "file: ok.csv, columns: {time: time_s, command: theta_cmd_deg, mach: a, airspeed: b}}",
    ),
    "campaign-name-with-a-dot": BASE.replace("name: broken", "name: bro.ken"),
    "matrix-parameter-of-a-named-profile": BASE.replace(
        "profile: [sine]", "profile: [sine]\n  profiles.sine.frequency_Hz: [1, 2]"
    ),
    "matrix-group-without-a-parameter": BASE.replace("profile: [sine]", "profiles.sine: [1, 2]"),
    "matrix-root-alone": BASE.replace("profile: [sine]", "rig: [1, 2]"),
    "no-profile-and-no-duration": "campaign: {name: x}\nactuator: locked\n"
    "controllers: {ol: {type: open_loop}}\n"
    "criteria: [{id: C, metric: control_effort_rms_V, limit: 5}]\n",
    "no-profile-with-a-duration": "campaign: {name: x}\nactuator: locked\n"
    "simulation: {duration_s: 0.1}\ncontrollers: {ol: {type: open_loop}}\n"
    "criteria: [{id: C, metric: control_effort_rms_V, limit: 5 V}]\n",
    "no-profile-coupled": "campaign: {name: x}\nsimulation: {duration_s: 0.1}\n"
    "controllers: {ol: {type: open_loop}}\n"
    "criteria: [{id: C, metric: control_effort_rms_V, limit: 5}]\n",
}
MONTE_CARLO = (
    "monte_carlo: {runs: 2, dispersions: {rig.shaft.stiffness_Nm_per_rad: DISPERSION}}\nmatrix:"
)
for name, dispersion in {
    "normal-sigma": "{distribution: normal, sigma: 10}",
    "normal-sigma-and-null-pct": "{distribution: normal, sigma: 10, sigma_pct: null}",
    "normal-both-sigmas": "{distribution: normal, sigma: 10, sigma_pct: 1}",
    "normal-with-low": "{distribution: normal, sigma: 10, low: 1}",
    "uniform-low-high": "{distribution: uniform, low: 900, high: 1000}",
    "uniform-spread": "{distribution: uniform, spread_pct: 5}",
    "uniform-low-and-spread": "{distribution: uniform, low: 900, spread_pct: 5}",
    "uniform-low-only": "{distribution: uniform, low: 900}",
    "uniform-all-three": "{distribution: uniform, low: 900, high: 1000, spread_pct: 5}",
    "uniform-with-sigma": "{distribution: uniform, spread_pct: 5, sigma: 1}",
    "uniform-high-below-low": "{distribution: uniform, low: 1000, high: 900}",
}.items():
    MORE[f"dispersion-{name}"] = BASE.replace(
        "matrix:", MONTE_CARLO.replace("DISPERSION", dispersion)
    )


def _corpus() -> dict[str, Maker]:
    """Every campaign: shipped, valid ones of the tests and their malformed ones."""
    cases: dict[str, Maker] = {f"shipped-{p.stem}": _shipped(p) for p in SHIPPED}
    cases["small"] = lambda folder: write_small(folder)
    cases["errors-base"] = _text(BASE, errors._write_inputs)
    for case, old, new, _ in errors.CASES:
        cases[f"errors-{case}"] = _text(
            new if old is None else BASE.replace(old, new, 1), errors._write_inputs
        )
    for case, make, _ in hostile.CASES:
        cases[f"hostile-{case}"] = make
    for case, (duration, rate, extra, _) in zip(
        hostile.RUNAWAY_IDS, hostile.RUNAWAY_CASES, strict=True
    ):
        cases[f"runaway-{case}"] = _text(
            hostile.RUNAWAY.format(duration=duration, rate=rate, extra=extra)
        )
    for name in ("MIXED", "LOADS_ONLY", "MC_FRICTION", "OVERLAP"):
        cases[f"run-matrix-{name.lower()}"] = _text(getattr(run_matrix, name))
    for actuator in ("prescribed", "locked"):
        text = run_matrix.NO_PROFILE.replace("ACTUATOR", actuator)
        cases[f"run-matrix-no-profile-{actuator}"] = _text(text)
        cases[f"run-matrix-no-profile-{actuator}-loads"] = _text(
            text + "loads: {spring: {type: proportional}}\n"
        )
    cases["run-matrix-double-ten-on-load-runs"] = _text(
        run_matrix.MIXED.replace("     applies_to: {load: torque_reference}}", "     }")
    )
    cases["run-matrix-axis-reaching-no-run"] = _text(
        run_matrix.LOADS_ONLY + "  torque_reference.frequency_Hz: [5, 20]\n"
    )
    for case, text in MORE.items():
        cases[f"more-{case}"] = _text(text, errors._write_inputs)
    return cases


CORPUS = _corpus()

# The campaigns `qualify validate` refuses and the schema accepts: each for a rule a schema
# cannot state (the case id -> the rule). A schema is checked against one document's values
# and keys; it cannot read files, compare values across fields, look names up in other
# sections, know the rig's parameters or the machine.
SCHEMA_CANNOT = {
    # files the campaign names, and what they hold
    "errors-missing-profile-file": "a file that exists",
    "errors-profile-file-bad-time": "a profile file's contents",
    "errors-rig-file-missing": "a file that exists",
    "errors-missing-hinge-table": "a file that exists",
    "hostile-ragged-table": "a table file's contents",
    "hostile-empty-table": "a table file's contents",
    "hostile-binary-table": "a table file's contents",
    "hostile-system-file-as-table": "a table file's contents",
    "hostile-huge-value-in-a-profile": "a profile file's contents",
    "hostile-missing-file-in-a-matrix": "a file that exists",
    "hostile-typo-in-a-rig-files-friction": "a rig file's contents",
    "hostile-rig-file-that-is-not-a-rig": "a rig file's contents",
    # values compared across fields or entries
    "errors-duplicate-criterion-id": "unique ids across the criteria",
    "errors-storage-rate": "the storage rate dividing the control rate",
    "more-dispersion-uniform-high-below-low": "high above low",
    "run-matrix-overlap": "drawn values that break a constraint between parameters",
    # names looked up in other sections
    "errors-matrix-unknown-profile": "matrix names defined under profiles",
    "run-matrix-double-ten-on-load-runs": "which runs a criterion judges",
    "run-matrix-axis-reaching-no-run": "which runs an axis reaches",
    # the rig's and the parts' parameters (paths and values in rig.set, the matrix, dispersions)
    "errors-matrix-bad-path": "a parameter path that exists",
    "errors-matrix-bad-controller-path": "a parameter path that exists",
    "errors-matrix-bad-value": "a value of a parameter the path names",
    "errors-rig-set-bad": "a rig parameter's value against another",
    "errors-dispersion-bad-path": "a parameter path that exists",
    "errors-dispersion-bad-load-path": "a parameter path that exists",
    "errors-dispersion-not-numeric": "a parameter that is a number",
    "hostile-next-line-in-a-matrix-axis": "a parameter path that exists",
    "hostile-newline-in-a-matrix-parameter-path": "a parameter path that exists",
    # the machine
    "runaway-1e8-run-matrix": "the run cap (runs counted over the matrix)",
    "runaway-1e5-draws-x-1e3-points": "the run cap (runs counted over the matrix)",
    "runaway-duration-1e9-s": "the memory of this machine",
    "runaway-rate-1e9-Hz": "the memory of this machine",
}
# Files that are no YAML document for a validator to check (refused by both, before any schema)
NOT_A_DOCUMENT = {
    "errors-bad-yaml": "YAML syntax",
    "errors-tab-yaml": "YAML syntax",
    "errors-duplicate-key": "a key given twice",
    "hostile-yaml-nested-50000-deep": "the YAML reader's depth limit",
    "hostile-5000-digit-integer": "the YAML reader's limit on an integer's digits",
}


def _document(path: Path) -> tuple[bool, Any]:
    """(read, the YAML document as plain data) of a campaign file, as a YAML-aware
    validator reads it: YAML 1.2, no Python objects."""
    try:
        return True, YAML(typ="safe").load(path.read_text(encoding="utf-8"))
    except Exception:  # any reader error: there is no document to check
        return False, None


def test_the_corpus_covers_the_tests_cases() -> None:
    assert len(CORPUS) == len(set(CORPUS))
    assert sum(name.startswith("errors-") for name in CORPUS) == len(errors.CASES) + 1
    assert sum(name.startswith("hostile-") for name in CORPUS) == len(hostile.CASES)
    listed = {**SCHEMA_CANNOT, **NOT_A_DOCUMENT}
    assert not set(listed) - set(CORPUS), "gaps listed for cases that do not exist"


@pytest.mark.parametrize("case", list(CORPUS))
def test_the_schema_rejects_what_validate_rejects(tmp_path: Path, capsys, case: str) -> None:
    path = CORPUS[case](tmp_path)
    capsys.readouterr()
    accepted = main(["validate", str(path)]) == 0
    err = capsys.readouterr().err
    read, document = _document(path)
    if case in NOT_A_DOCUMENT:
        assert not read and not accepted, err
        return
    assert read, "the YAML reader refuses it: list it in NOT_A_DOCUMENT"
    schema_error = best_match(VALIDATOR.iter_errors(document))
    if accepted:
        assert schema_error is None, f"the schema refuses a valid campaign: {schema_error}"
    elif case in SCHEMA_CANNOT:
        assert schema_error is None, (
            f"the schema now refuses it ({schema_error.message}): no longer a gap, remove "
            f"{case!r} from SCHEMA_CANNOT"
        )
    else:
        assert schema_error is not None, f"validate refuses it and the schema accepts it:\n{err}"
