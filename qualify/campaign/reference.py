"""The campaign authoring reference (docs/campaigns.md), generated from the schema.

``qualify schema --markdown`` prints it; a test checks the shipped file is current.
"""

from __future__ import annotations

import json
from typing import Any

from qualify.campaign.schema import Campaign
from qualify.evaluate.criteria import METRICS

HEADER = """# Campaign authoring reference

Generated from the schema by `qualify schema --markdown`; do not edit by hand.
A campaign is a YAML file; `qualify validate FILE` checks it and `qualify schema`
prints the JSON Schema for editors. Units are SI and named in the keys; angles
and other edge units say so (`_deg`, `_Hz`, `_pct`).
"""


FOOTER = """
## Files, paths and trust

Every file a campaign names (`rig.from`, a recorded profile's `file`, a
hinge-moment table's `file`, and file paths given as matrix values) is read
relative to the folder of the campaign file that names it, whatever the
current directory. Absolute paths, `../` and symbolic links are allowed:
**a campaign is a trusted input, like code**: it chooses which files
`qualify` reads (never writes: every output goes under `--out`).
`qualify run --confine` and `qualify validate --confine` keep every read
inside the campaign file's folder tree (links followed) and refuse anything
else with the line that names it; the shipped campaigns read `../rigs`,
`../profiles` and `../tables`, so they are not confined. Error messages name
files and fields and never echo a file's contents (a cell is cut to 24
characters). CSV inputs larger than 1 GB, YAML files larger than 1 MB,
nested more than 32 levels or expanding (through aliases) to more than
100,000 values are refused.

## What a campaign costs

`qualify validate` prints, for each campaign, its runs (counted from the
matrix and the Monte Carlo draws without expanding them), the simulated
seconds, and estimates of the time on the given `--jobs`, the memory of one
worker and the disk its outputs take; `run` and `validate` refuse (exit 2) a
campaign of more than `--max-runs` runs (100,000), or one whose workers need
more memory than the machine has available, or (`run`) whose outputs need
more than the free disk under `--out`, unless `--force`. The estimates come
from measured constants (`qualify/campaign/cost.py`): about 320 bytes of
memory per control period of a run, 5 bytes per stored value, 55 bytes per
logged value (run and campaign recordings), 150 kB of pages per run; the disk
estimate is checked to be within a factor of two of what a campaign writes.
"""


def _type(prop: dict[str, Any]) -> str:
    if "$ref" in prop:
        return prop["$ref"].split("/")[-1]
    if "anyOf" in prop:
        return " or ".join(_type(p) for p in prop["anyOf"])
    if "oneOf" in prop:
        return " or ".join(_type(p) for p in prop["oneOf"])
    if "enum" in prop:
        return " / ".join(f"`{v}`" for v in prop["enum"])
    if "const" in prop:
        return f"`{prop['const']}`"
    if "patternProperties" in prop:
        (value,) = prop["patternProperties"].values()
        return f"mapping of name to {_type(value)}"
    kind = prop.get("type", "any")
    if kind == "array":
        return f"list of {_type(prop.get('items', {}))}"
    if kind == "object" and "additionalProperties" in prop:
        value = prop["additionalProperties"]
        return f"mapping of name to {_type(value) if isinstance(value, dict) else 'any'}"
    return {
        "number": "number",
        "integer": "integer",
        "string": "string",
        "boolean": "boolean",
        "null": "null",
    }.get(kind, kind)


def _default(name: str, prop: dict[str, Any], required: list[str]) -> str:
    if name in required:
        return "required"
    if "default" in prop:
        return f"`{json.dumps(prop['default'])}`"
    return ""


def _table(model: dict[str, Any]) -> list[str]:
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    required = model.get("required", [])
    for name, prop in model.get("properties", {}).items():
        meaning = (prop.get("description") or "").replace("\n", " ").replace("|", "/")
        rows.append(f"| `{name}` | {_type(prop)} | {_default(name, prop, required)} | {meaning} |")
    return rows


def render_reference() -> str:
    """The Markdown reference of every campaign key and every metric."""
    schema = Campaign.model_json_schema(by_alias=True)
    lines = [HEADER, "## Top level (`Campaign`)", "", *_table(schema), ""]
    for name, model in sorted(schema.get("$defs", {}).items()):
        if "properties" not in model:
            continue
        description = (model.get("description") or "").strip().replace("\n", " ")
        lines += [f"## `{name}`", "", description, "", *_table(model), ""]
    lines += ["## Metrics", "", "| metric | unit | limit is | meaning |", "|---|---|---|---|"]
    for metric in METRICS.values():
        sense = "an upper bound" if metric.sense == "max" else "a lower bound"
        lines.append(f"| `{metric.name}` | {metric.unit} | {sense} | {metric.description} |")
    return "\n".join([*lines, FOOTER]).rstrip() + "\n"
