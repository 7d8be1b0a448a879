"""The campaign fuzzer (issue 23): campaigns generated from the project's JSON Schema and
mutations of the shipped campaigns, through ``qualify validate`` (and a few through ``qualify
run`` with tiny durations). Whatever the file holds, the outcome is a verdict or one error line
per problem, exit 2, never a traceback, and each case ends within a time bound.

The default profile is derandomized (the same cases on every run, so CI is deterministic) and
stores no example database. ``QUALIFY_FUZZ_SCALE=N`` runs N times as many cases from a random
seed (hypothesis prints the seed and the failing case); see the README's "Tests".
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import re
import shutil
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from ruamel.yaml import YAML

from qualify.campaign.json_schema import kinds_of
from qualify.cli import main
from tests.campaign_files import SHIPPED

hypothesis_jsonschema = pytest.importorskip("hypothesis_jsonschema")

ROOT = Path(__file__).resolve().parents[1]
SCALE = max(1, int(os.environ.get("QUALIFY_FUZZ_SCALE", "1")))
# A hang detector, not a speed test: a case takes milliseconds to a few tenths of a second;
# the bound is generous for a loaded machine and can be raised (QUALIFY_FUZZ_DEADLINE_S).
DEADLINE = timedelta(seconds=float(os.environ.get("QUALIFY_FUZZ_DEADLINE_S", "10")))

FUZZ = settings(
    derandomize=SCALE == 1,
    database=None,
    deadline=DEADLINE,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# The error line: "qualify: error: <file>:<line>: <field>: <what>", one line per problem
# (a campaign with several mistakes names each on its own line, the first one prefixed).
ERROR_LINE = re.compile(r"^qualify: error: \S")
PROBLEM_LINE = re.compile(r"^\S[^:]*:\d+: \S")


def _qualify(argv: list[str]) -> tuple[int, str, str]:
    """``qualify argv`` in this process: its exit status, stdout and stderr. Any exception
    but the command's own exit is a bug and propagates to hypothesis."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


def _assert_clean(status: int, err: str, allowed: tuple[int, ...]) -> None:
    event(f"exit {status}")  # --hypothesis-show-statistics: how many cases got how far
    assert status in allowed, f"exit {status}\n{err}"
    assert "Traceback" not in err, err
    lines = err.splitlines()
    if status == 2:
        assert lines, "exit 2 without a message"
        assert ERROR_LINE.match(lines[0]), err
        for line in lines[1:]:
            assert PROBLEM_LINE.match(line), f"not a 'file:line: field: what' line:\n{err}"
    else:
        for line in lines:  # the only stderr of a valid campaign: warnings, progress off
            assert line.startswith("qualify: warning: "), err


# --- campaigns generated from schema/campaign.schema.json -------------------------------------


def _small(node: Any) -> Any:
    """The schema with lists, open mappings and free strings kept short (generation time grows
    with the size of a case; the loader's size limits have their own cases)."""
    if isinstance(node, dict):
        node = {key: _small(value) for key, value in node.items()}
        if node.get("type") == "array":
            node["maxItems"] = max(node.get("minItems", 0), min(node.get("maxItems", 3), 3))
        open_mapping = "patternProperties" in node or isinstance(
            node.get("additionalProperties"), dict
        )
        if node.get("type") == "object" and open_mapping:
            node["maxProperties"] = max(node.get("minProperties", 0), 3)
        if node.get("type") == "string" and not {"pattern", "const", "enum"} & set(node):
            node.setdefault("maxLength", 16)
        return node
    if isinstance(node, list):
        return [_small(item) for item in node]
    return node


def _generable(node: Any) -> Any:
    """The schema hypothesis-jsonschema generates from. A kind chosen by its ``type`` (``if``/
    ``then`` on it in the schema, for validators' messages) as ``oneOf`` of the kinds, each
    requiring its ``type``: the same documents, drawn directly instead of filtered. The rules
    between keys (the other ``if``/``then``) are left out: hypothesis-jsonschema can only meet
    them by filtering, too slowly; a campaign that breaks one is refused by validate, cleanly,
    which is what the test checks."""
    if isinstance(node, list):
        return [_generable(item) for item in node]
    if not isinstance(node, dict):
        return node
    node = dict(node)
    kinds = kinds_of(node)
    if kinds is not None:
        node["oneOf"] = [{"$ref": ref} for ref in kinds]
        del node["allOf"]
    for key in ("if", "then", "else"):
        node.pop(key, None)
    if "allOf" in node:
        node["allOf"] = [rule for rule in node["allOf"] if "if" not in rule]
        if not node["allOf"]:
            del node["allOf"]
    return {key: _generable(value) for key, value in node.items()}


def _memoised_jsonschema() -> None:
    """hypothesis-jsonschema builds the strategy of every object's members again at each draw
    (canonicalising and merging their schemas), 0.7 s a campaign here; built once, 20-50 ms.
    Private functions: without them it is only slower."""
    module = __import__("hypothesis_jsonschema._from_schema", fromlist=["_"])
    encode = __import__("hypothesis_jsonschema._encode", fromlist=["_"]).encode_canonical_json
    for name in ("__from_schema", "merged_as_strategies"):
        original = module.__dict__.get(name)
        if original is None or getattr(original, "_memoised", False):
            continue

        def memoised(schema, *, alphabet, custom_formats, _original=original, _cache={}):  # noqa: B006
            key = (encode(schema), id(alphabet), id(custom_formats))
            if key not in _cache:
                _cache[key] = _original(schema, alphabet=alphabet, custom_formats=custom_formats)
            return _cache[key]

        memoised._memoised = True
        module.__dict__[name] = memoised


_memoised_jsonschema()
SCHEMA = json.loads((ROOT / "schema" / "campaign.schema.json").read_text())
GENERATED = hypothesis_jsonschema.from_schema(_small(_generable(SCHEMA)), allow_x00=False)


def _scalar(value: Any) -> str:
    """A YAML 1.2 scalar for a JSON-like value (strings double-quoted, every character that is
    not printable ASCII escaped, so the file holds exactly the value)."""
    if value is None or isinstance(value, bool):
        return {None: "null", True: "true", False: "false"}[value]
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        return {math.inf: ".inf", -math.inf: "-.inf"}.get(value, repr(value))
    escaped = []
    for c in str(value):
        if c in '"\\':
            escaped.append("\\" + c)
        elif " " <= c <= "~":
            escaped.append(c)
        else:
            escaped.append(f"\\u{ord(c):04x}" if ord(c) < 0x10000 else f"\\U{ord(c):08x}")
    return '"' + "".join(escaped) + '"'


def _yaml(node: Any, indent: str = "") -> str:
    """Block-style YAML of plain data (mappings and lists nest on their own lines, so error
    lines point into a multi-line file, as a user's would)."""
    lines = []
    if isinstance(node, dict) and node:
        for key, value in node.items():
            head = f"{indent}{_scalar(key)}:"
            nested = isinstance(value, dict | list) and value
            lines.append(
                head + ("\n" + _yaml(value, indent + "  ") if nested else " " + _flow(value))
            )
    elif isinstance(node, list) and node:
        for item in node:
            nested = isinstance(item, dict | list) and item
            lines.append(
                f"{indent}-" + ("\n" + _yaml(item, indent + "  ") if nested else " " + _flow(item))
            )
    else:
        lines.append(indent + _flow(node))
    return "\n".join(lines)


def _flow(value: Any) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_scalar(k)}: {_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    return _scalar(value)


def _dump(document: Any, path: Path) -> None:
    path.write_text(_yaml(document) + "\n", encoding="utf-8")


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    """A copy of the shipped campaigns with the folders their relative paths name."""
    folder = tmp_path_factory.mktemp("fuzz")
    for name in ("campaigns", "logs", "profiles", "rigs", "tables"):
        shutil.copytree(ROOT / name, folder / name)
    return folder


@settings(FUZZ, max_examples=500 * SCALE)
@given(document=GENERATED)
def test_campaigns_from_the_json_schema_validate_or_fail_cleanly(scratch: Path, document) -> None:
    path = scratch / "campaigns" / "generated.yaml"  # ../profiles, ../rigs resolve
    _dump(document, path)
    status, _, err = _qualify(["validate", str(path)])
    _assert_clean(status, err, (0, 2))


# --- mutations of the shipped campaigns ---------------------------------------------------------

BOUNDARY = [
    0,
    -1,
    1,
    0.0,
    -0.0,
    1e-300,
    5e-324,
    1e308,
    -1e308,
    math.nan,
    math.inf,
    -math.inf,
    2**31,
    2**53 + 1,
    2**63 - 1,
    2**63,
    2**64,
    -(2**63),
    10**30,
    10**400,
    100_001,  # one above the Monte Carlo cap
    "",
    " ",
    "0",
    "nan",
    ".inf",
    "1e999",
    "0.5 deg",
    "-1 Nm",
    "1e999 Nm",
    "../" * 8 + "etc/passwd",
    "/dev/zero",
    ".",
    "campaigns",
    "é" * 70,
    [],
    {},
    [None],
    [[]],
    {"type": "sine"},
    {"": None},
    True,
    False,
    None,
]
VALUES = st.one_of(
    st.sampled_from(BOUNDARY).map(copy.deepcopy),  # a fresh {} or [] each time: mutated later
    st.integers(),
    st.floats(),
    st.text(max_size=12),
    st.lists(st.one_of(st.integers(), st.text(max_size=4)), max_size=3),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=2),
)
KEYS = st.one_of(
    st.sampled_from(["type", "file", "from", "name", "runs", "duration_s", "set", "x", ""]),
    st.text(max_size=10),
)


def _containers(node: Any, path: tuple = ()) -> list[tuple]:
    """Paths to every mapping and list in the document (the root is ())."""
    found = []
    if isinstance(node, dict | list):
        found.append(path)
        items = node.items() if isinstance(node, dict) else enumerate(node)
        for key, value in items:
            found.extend(_containers(value, (*path, key)))
    return found


def _at(document: Any, path: tuple) -> Any:
    for key in path:
        document = document[key]
    return document


@st.composite
def _mutation(draw, document: Any) -> str:
    """Mutate the parsed document in place, once; say how (hypothesis shows it on failure)."""
    path = draw(st.sampled_from(_containers(document)))
    node = _at(document, path)
    keys = list(node) if isinstance(node, dict) else list(range(len(node)))
    operations = ["insert"] + (["replace", "delete", "number", "rename"] if keys else [])
    if isinstance(node, list) and keys:
        operations.append("duplicate")
    operation = draw(st.sampled_from(operations))
    if operation == "insert":
        if isinstance(node, dict):
            key, value = draw(KEYS), draw(VALUES)
            node[key] = value
            return f"{path}: insert {key!r}: {value!r}"
        value = draw(VALUES)
        node.append(value)
        return f"{path}: append {value!r}"
    key = draw(st.sampled_from(keys))
    where = f"{(*path, key)}"
    if operation == "replace":
        node[key] = draw(VALUES)
        return f"{where} = {node[key]!r}"
    if operation == "number":  # near the value there: sign, scale, just beyond it
        old = node[key]
        base = old if isinstance(old, int | float) and not isinstance(old, bool) else 1.0
        factor = draw(st.sampled_from([-1, 0, 1e-9, 1e-3, 10, 1e3, 1e9, 1e300]))
        offset = draw(st.sampled_from([0, 1, -1, 1e-12]))
        try:
            node[key] = base * factor + offset
        except OverflowError:  # an integer beyond any float, from an earlier mutation
            node[key] = base * 10**9 + offset
        return f"{where} = {node[key]!r} (was {old!r})"
    if operation == "delete":
        del node[key]
        return f"del {where}"
    if operation == "duplicate":
        node.insert(key, json.loads(json.dumps(node[key], default=str)))
        return f"duplicate {where}"
    new = draw(st.one_of(KEYS, st.just(f"{key}_"), st.just(str(key).upper())))
    if isinstance(node, dict):  # in place, keeping the order of the keys
        items = [(new if k == key else k, v) for k, v in node.items()]
        node.clear()
        node.update(items)
    else:  # a list has no keys: its item becomes a one-key mapping
        node[key] = {new: node[key]}
    return f"rename {where} -> {new!r}"


_SHIPPED_DATA = {path: json.dumps(YAML(typ="safe").load(path.read_text())) for path in SHIPPED}


def _parse(path: Path) -> Any:
    """A shipped campaign as plain data, a fresh copy."""
    return json.loads(_SHIPPED_DATA[path])


@st.composite
def _mutant(draw, prepare=None, least=1, most=3) -> tuple[Path, Any, list[str]]:
    """A shipped campaign (``prepare``d first), mutated ``least`` to ``most`` times."""
    source = draw(st.sampled_from(SHIPPED))
    document = _parse(source)
    if prepare is not None:
        prepare(document)
    how = [draw(_mutation(document)) for _ in range(draw(st.integers(least, most)))]
    return source, document, how


@settings(FUZZ, max_examples=1500 * SCALE)
@given(mutant=_mutant())
def test_mutated_shipped_campaigns_validate_or_fail_cleanly(scratch: Path, mutant) -> None:
    source, document, _ = mutant
    path = scratch / "campaigns" / f"mutant-{source.name}"
    _dump(document, path)
    status, _, err = _qualify(["validate", str(path)])
    _assert_clean(status, err, (0, 2))


# --- a sample through qualify run ---------------------------------------------------------------

TINY_S, TINY_RATE_HZ = 0.05, 2000.0


def _tiny(document: Any) -> None:
    """The shipped campaign shrunk to runs of 0.05 s at 2 kHz (the actuator's servo too: its
    rate must divide the loop's), at most two values an axis and two Monte Carlo draws, its
    windows inside the run."""
    simulation = document.setdefault("simulation", {})
    simulation["duration_s"], simulation["control_rate_Hz"] = TINY_S, TINY_RATE_HZ
    rig = document.setdefault("rig", {})
    rig["set"] = {**(rig.get("set") or {}), "actuator.servo.sample_rate_Hz": TINY_RATE_HZ}
    if "storage_rate_Hz" in simulation:
        simulation["storage_rate_Hz"] = TINY_RATE_HZ / 2
    for axis, values in document.get("matrix", {}).items():
        document["matrix"][axis] = values[:2]
    if "monte_carlo" in document:
        document["monte_carlo"]["runs"] = 2
    for criterion in document["criteria"]:
        if "window" in criterion:
            criterion["window"] = {"start_s": TINY_S / 5}


def _cheap(path: Path) -> bool:
    """Whether the campaign is small enough to run here (a mutant may ask for 10^5 draws or
    10^4 s runs; validate's cost check is what judges those). Invalid ones are cheap."""
    from qualify.campaign.cost import estimate
    from qualify.campaign.loader import load_campaign
    from qualify.errors import QualifyError

    try:
        cost = estimate(load_campaign(path))
    except QualifyError:
        return True
    return cost.runs <= 8 and cost.cpu_s <= 3.0


@pytest.mark.slow
@settings(
    FUZZ,
    max_examples=24 * SCALE,
    deadline=DEADLINE * 6,  # a run's first simulation loads the compiled kernel
)
@given(mutant=_mutant(prepare=_tiny, least=0, most=1))  # shrunk first; a mutation may undo it
def test_a_sample_of_mutants_runs_or_fails_cleanly(scratch: Path, mutant) -> None:
    source, document, _ = mutant
    path = scratch / "campaigns" / f"running-{source.name}"
    _dump(document, path)
    assume(_cheap(path))
    out = scratch / "out"
    shutil.rmtree(out, ignore_errors=True)
    status, _, err = _qualify(
        ["run", str(path), "--out", str(out), "--no-rerun", "--jobs", "1", "--no-progress"]
    )
    _assert_clean(status, err, (0, 1, 2))
    if status == 2:
        assert not out.exists() or not any(out.iterdir()), "exit 2 left outputs behind"


def test_the_shipped_campaigns_shrunk_still_run(scratch: Path) -> None:
    """The run sample's baseline: every shipped campaign, shrunk, is valid (else its mutants
    would only test the same refusal)."""
    for source in SHIPPED:
        document = _parse(source)
        _tiny(document)
        path = scratch / "campaigns" / f"tiny-{source.name}"
        _dump(document, path)
        status, _, err = _qualify(["validate", str(path)])
        assert status == 0, err
