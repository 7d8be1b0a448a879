"""The campaign authoring reference (docs/campaigns.md), generated from the schema.

``qualify schema --markdown`` prints it; a test checks the shipped file is current.
"""

from __future__ import annotations

import json
from typing import Any

from qualify.campaign.json_schema import SCHEMA_ID, campaign_json_schema, kinds_of
from qualify.evaluate.metrics import METRICS

HEADER = f"""# Campaign authoring reference

Generated from the schema by `qualify schema --markdown`; do not edit by hand.
A campaign is a YAML file; `qualify validate FILE` checks it and `qualify schema`
prints the JSON Schema for editors. Units are SI and named in the keys; angles
and other edge units say so (`_deg`, `_Hz`, `_pct`).

The JSON Schema (`schema/campaign.schema.json`, draft 2020-12) has the `$id`
`{SCHEMA_ID}`: the project has no web address, so the id is
a name in the reserved `.invalid` domain, one per version of qualify, not a
place to download it from; editors read the file named by the
`# yaml-language-server: $schema=` line at the top of each campaign. It
checks every key's type, range and pattern (limits: a number and a unit of the
metric's kind), the keys of the kind a `type` (or `distribution`) names, and
which sections go together. `qualify validate` checks, beyond it: that
criterion ids are unique, that the names in the matrix are defined, parameter
paths and their values (`rig.set`, matrix axes, dispersions), cross-field
rules inside a section (a uniform dispersion's `high` above `low`, waypoint
times increasing, a fuzzy input's `maximum` above `minimum`, the storage rate
dividing the control rate ...), every file a campaign names and what it
holds (a baseline criterion's folder: an accepted baseline whose results.json
still has the SHA-256 it was accepted with, docs/baselines.md), and what the
campaign costs.
"""


FOOTER = """
## Parameter paths

`rig.set`, a matrix axis and a Monte Carlo dispersion name one parameter by
its dotted path: `shaft.stiffness_Nm_per_rad` inside `rig.set`, and, in the
matrix and the dispersions, from the part of the run it is in
(`rig.shaft.stiffness_Nm_per_rad`, `controller.lambda_1_per_s`,
`load.gradient_Nm_per_deg`, `profile.frequency_Hz`,
`torque_reference.frequency_Hz`). The rules are the same everywhere
(`qualify/validation.py`): a mapping given for a group of parameters changes
the keys it names and the others keep their values, unless it names another
kind (`model` of the rig's friction, `type` of a controller, load or profile):
then that kind's defaults stand for what it does not give; setting `model` or
`type` alone starts the group from the new kind's defaults too. A path that
does not exist is refused with the line that names it and the closest name
(`no parameter 'stifness' (did you mean 'stiffness_Nm_per_rad'?)`).

## The run matrix: which runs an axis, a dispersion and a criterion reach

A run is one choice of profile, load and controller, times the values of
the parameter axes that reach it, times the Monte Carlo draws. A campaign
with both `loads` and a `torque_reference` has the torque reference as one
more choice of the load axis, named `torque_reference`: those runs track the
sine directly (double-ten), the others the load calculated from the angle.

A path reaches the runs that have what it names: `rig.*` every run;
`profile.*`, `load.*`, `controller.*` and `torque_reference.*` every run
that has that part (a profile without the parameter is an error naming the
profile); `profiles.<name>.*`, `loads.<name>.*` and `controllers.<name>.*`
the runs of that one profile, load or controller. An axis multiplies the runs
it reaches and leaves the others single, so `matrix:
{profiles.chirp.end_frequency_Hz: [4, 8]}` next to a sine profile gives one
sine run and two chirp runs, and `torque_reference.frequency_Hz: [5, 20]`
in a campaign of loads and a torque reference multiplies only the
torque-reference runs. A path that reaches no run is an error. A dispersion
is drawn for every run (so every matrix point meets the same draws) and
applied where it reaches; the dispersions of a draw are applied together, so
a constraint between two of them (a friction's static torque at least its
Coulomb torque) is checked on the drawn values: a draw that breaks it is an
error naming the run and its values, or drawn again with
`monte_carlo.invalid_draws: redraw`.

The actuator mode is the campaign's: with `actuator: coupled` the
torque-reference runs follow their profile too (the double-ten with the
actuator moving, the seed's disturbance case); a double-ten with the
actuator locked is a campaign of its own. Each run's seed (its sensor noise)
comes from the campaign's `seed`, its Monte Carlo draw and its run id, never
its position: adding a value to an axis (or a profile, load or controller
where there are several already) leaves the other runs bit-identical, so
`qualify compare` matches them unchanged.

A criterion judges every run unless it says `applies_to`: keys are `profile`,
`load`, `controller` or a parameter axis of the matrix, values one choice or
a list (`applies_to: {load: torque_reference}`). Statistics, yields and
junit.xml count the runs a criterion judges; the run matrix shows `n/a`
elsewhere. A double-ten criterion that would judge a run tracking a load,
and a criterion that judges no run, are errors naming the criterion's line.

## Files, paths and trust

Every file a campaign names (`rig.from`, a recorded profile's `file`, a
hinge-moment table's `file`, a baseline criterion's `folder`, and file paths given
as matrix values) is read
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
memory per control period of a run, 5 bytes per stored value, 27.5 bytes per
logged value (a run's recording, its only copy), 150 kB of pages per run that
keeps its detail and 6 kB for one that does not (the keep policy, below); the
disk estimate is checked to be within a factor of two of what a campaign writes.
A run judged on a rig log (`measured`) is counted without its log's length (the
log is not read to validate): the line says so, and the time and disk it gives
leave out that run's signals and model check.

## Which runs keep their detail (`keep:`)

A run's *detail* is its full-rate `signals.parquet` (at the storage rate),
`controller.parquet`, its Rerun recording and its page. Every run, whatever
is kept, has its record in `results.json` (parameters, metrics, criteria,
verdict, timing), `runs/<id>/spec.json` and `result.json`, its test case in
`junit.xml`, and counts in the yields, the statistics, the histograms, the
sensitivity review and the envelopes (their minimum and maximum over every run;
their percentiles over every run up to `envelope_sample_runs`, a sample
above). With the defaults a campaign of at most 200 runs (`all_up_to`)
keeps every run's detail; a larger one keeps it for every run judged on a
rig log (`measured`: always; the envelopes are the simulated runs' only),
every failing or errored run (`failed`), the 5 worst runs of each criterion
(`worst`: smallest margin, a metric without a finite value first, ties to
the lower run index) and a sample of 10 runs (`sample`: the runs with the smallest
SHA-256 of the seed and the run id, so that runs added beside them can take a
place in the sample but not reshuffle it); the others keep their record, and their
signals every n-th sample with `others_rate_Hz`. The shipped 120-run Monte
Carlo campaign keeps everything; grown to 10,000 runs it keeps the detail of
a few dozen.

The kept set is a function of the seed and the runs' results alone (never of
which worker finished first), so any `--jobs`, Dask and `--resume` give the
same set; `results.json` says which runs kept their detail and why
(`kept.runs`: `all`, `measured`, `failed`, `worst:<criterion>`, `sample`) under which
policy (`kept.policy`). The worst runs are known only when every run has
finished: a passing run that turns out to be one of them runs again with its
detail (the same numbers: a run is deterministic), at most `worst` runs per
criterion. A run that keeps no detail unless it fails, stores no signals
and is judged only by criteria on the tracking signals (torque and position
tracking, double-ten, surplus torque, step response, controller effort)
records those signals alone, a loop about a tenth faster; if it fails it
runs again with every signal, for its detail (a worker whose runs fail more
than one in ten stops recording the tracking signals alone: it would cost
more than it saves). `qualify judge` judges every run: a run that kept no
signals is simulated again to be judged, and `judge` says how many were; a
run that the policy keeps under the new criteria but that has no stored
detail is named, and `qualify run --resume` stores it.

    keep: {all_up_to: 0, worst: 3, sample: 20, others_rate_Hz: 10}
"""


def _type(prop: dict[str, Any]) -> str:
    kinds = kinds_of(prop)
    if kinds is not None:
        return " or ".join(_type({"$ref": ref}) for ref in kinds)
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


def _paragraphs(description: str) -> list[str]:
    """A model's docstring as Markdown paragraphs (each followed by a blank line)."""
    lines = []
    for paragraph in description.strip().split("\n\n"):
        lines += [" ".join(line.strip() for line in paragraph.splitlines()), ""]
    return lines


def render_reference() -> str:
    """The Markdown reference of every campaign key and every metric."""
    schema = campaign_json_schema()
    lines = [HEADER, "## Top level (`Campaign`)", "", *_table(schema), ""]
    for name, model in sorted(schema.get("$defs", {}).items()):
        if "properties" not in model:
            continue
        lines += [f"## `{name}`", "", *_paragraphs(model.get("description") or ""), *_table(model)]
        lines.append("")
    lines += ["## Metrics", "", "| metric | unit | limit is | meaning |", "|---|---|---|---|"]
    for metric in METRICS.values():
        sense = "an upper bound" if metric.sense == "max" else "a lower bound"
        meaning = metric.description.replace("|", "\\|")  # a cell's | would end it
        lines.append(f"| `{metric.name}` | {metric.unit} | {sense} | {meaning} |")
    return "\n".join([*lines, FOOTER]).rstrip() + "\n"
