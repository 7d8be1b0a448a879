"""The campaign file's schema: what a test engineer writes, validated field by field.

A campaign names the rig (a parameter set with overrides), the actuator mode,
the controllers, the loads, the profiles, the criteria, and how runs are
generated: a matrix (cartesian product of lists) and/or Monte Carlo
dispersions. ``docs/campaigns.md`` is generated from this schema.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    TypeAdapter,
    field_validator,
    model_validator,
)
from pydantic_core import core_schema

from qualify.campaign.quantities import QuantityError, quantity_pattern, to_unit, units_of_kind
from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop, PidFeedforward, SlidingMode
from qualify.evaluate.baseline import baseline_metric, signal_unit
from qualify.evaluate.metrics import BASELINE_UNITS, METRICS
from qualify.fields import Finite, NonNegative, Positive, StrictModel, given_in_json
from qualify.io.tables import cell_text
from qualify.loads import HingeMomentLoad, ProportionalLoad
from qualify.measured.spec import MeasuredSpec
from qualify.profiles import (
    ChirpProfile,
    ManoeuvreProfile,
    MultiSineProfile,
    RecordedProfile,
    SineProfile,
    StepProfile,
    StepSequenceProfile,
    TrapezoidProfile,
)
from qualify.units import UNITS
from qualify.validation import did_you_mean

Identifier = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")]
ControllerSpec = Annotated[
    AdaptiveFuzzySlidingMode | SlidingMode | PidFeedforward | OpenLoop, Field(discriminator="type")
]
ProfileSpec = Annotated[
    SineProfile
    | MultiSineProfile
    | ChirpProfile
    | StepProfile
    | StepSequenceProfile
    | TrapezoidProfile
    | ManoeuvreProfile
    | RecordedProfile,
    Field(discriminator="type"),
]
LoadSpec = Annotated[ProportionalLoad | HingeMomentLoad, Field(discriminator="type")]
PARTS = {"controller": ControllerSpec, "load": LoadSpec, "profile": ProfileSpec}
# validate one part of a run specification (expand and the workers use them)
ADAPTERS = {name: TypeAdapter(part) for name, part in PARTS.items()}


BASELINE_METRICS = tuple(baseline_metric(unit) for unit in BASELINE_UNITS)


def _known_metric(name: str) -> str:
    if name not in METRICS:
        raise ValueError(
            f"unknown metric {name!r}{did_you_mean(name, METRICS)}; the metrics are listed "
            "in docs/campaigns.md (a plug-in's metric needs qualify --plugin FILE)"
        )
    return name


class _MetricNames:
    """The names in METRICS when a campaign is validated or the schema written, so that
    metrics a plug-in registers (``qualify --plugin``) are names like the built-in ones."""

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> Any:
        return core_schema.no_info_after_validator_function(_known_metric, handler(source))

    def __get_pydantic_json_schema__(self, schema: Any, handler: GetJsonSchemaHandler) -> Any:
        return {"type": "string", "enum": [m for m in METRICS if m not in BASELINE_METRICS]}


MetricName = Annotated[str, _MetricNames()]
PARAMETER_ROOTS = ("rig", "controller", "load", "profile", "torque_reference")
SELECTOR_AXES = {"profile": "profiles", "load": "loads", "controller": "controllers"}
LOAD_REFERENCE = "torque_reference"  # the load axis's choice for the campaign's torque reference
NAMED_ROOTS = {group: axis for axis, group in SELECTOR_AXES.items()}  # profiles.<name> -> profile
# A mapping keyed by Identifier: pydantic's JSON Schema gives the name pattern as
# patternProperties, which alone lets any other key through with any value; say it does not.
NAMES_ONLY = {"additionalProperties": False}
# JSON Schema: a parameter path as `_check_path` reads it, `<root>.<parameter>` or
# `<group>.<name>.<parameter>` (the names and parameters it then checks, a schema cannot see)
PARAMETER_PATH = (
    rf"^(?:{'|'.join(PARAMETER_ROOTS)})\.[\s\S]"
    rf"|^(?:{'|'.join(SELECTOR_AXES.values())})\.[^.]*\.[\s\S]"
)
NON_EMPTY_MAPPING = {"type": "object", "minProperties": 1}


class CampaignInfo(StrictModel):
    """Who and what the campaign is about."""

    name: Identifier = Field(
        description="Campaign id; also the name of its output folder.",
        json_schema_extra={"pattern": r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"},  # no '.'
    )
    description: str = Field("", description="One or two sentences for the report.")

    @field_validator("name")
    @classmethod
    def _name_is_a_folder_name(cls, value: str) -> str:
        if "." in value:  # <out>/index.html, <out>/x.rrd, ..., and never '..'
            raise ValueError(
                f"expected letters, digits, '_' and '-' (a folder beside <out>/index.html), "
                f"got {value!r}"
            )
        return value

    unit_under_test: dict[str, str] = Field(
        default_factory=dict,
        description="Identification of the unit under test (e.g. name, part_number, serial).",
    )


class RigSpec(StrictModel):
    """The rig: the seed's parameters, optionally a shared rig file, and dotted overrides."""

    from_file: Path | None = Field(
        None,
        alias="from",
        description="YAML file of rig parameters (nested like `qualify.rig.Rig`), relative "
        "to this campaign file; shared by several campaigns.",
    )
    set: dict[str, Any] = Field(
        default_factory=dict,
        description="Overrides by dotted path, e.g. `friction.enabled: false`, applied last.",
    )


class SimulationSpec(StrictModel):
    """How runs are integrated and stored."""

    control_rate_Hz: Positive = Field(10_000.0, description="Control and sampling rate [Hz].")
    substeps: Annotated[int, Field(ge=1, le=1000)] | None = Field(
        None, description="RK4 substeps per control period; default chosen from the plant."
    )
    duration_s: Positive | None = Field(
        None, description="Run length [s]; default the profile's duration."
    )
    storage_rate_Hz: Positive | None = Field(
        None,
        description="Rate of the stored signals.parquet [Hz] (every n-th sample); default the "
        "control rate. Criteria are always evaluated at the control rate.",
    )


class LoggingSpec(StrictModel):
    """Rerun recordings of the runs (one file per run and one for the campaign)."""

    rerun: bool = Field(True, description="Write Rerun recordings (`qualify run --no-rerun` too).")
    rate_Hz: Positive = Field(
        1000.0,
        description="Logged samples per second per signal [Hz], min/max decimated so peaks "
        "survive; the control rate logs every sample.",
    )


class KeepSpec(StrictModel):
    """Which runs keep their per-run detail (full-rate signals, recording, page); every run
    keeps its metrics, criteria and verdict in results.json and junit.xml whatever is kept."""

    all_up_to: Annotated[int, Field(ge=0)] = Field(
        200,
        description="A campaign of at most this many runs keeps every run's detail; above it, "
        "the rules below choose.",
    )
    failed: bool = Field(True, description="Every failing or errored run keeps its detail.")
    worst: Annotated[int, Field(ge=0, le=1000)] = Field(
        5,
        description="The worst runs of each criterion (smallest margin; ties: the first run) "
        "keep their detail.",
    )
    sample: Annotated[int, Field(ge=0, le=10_000)] = Field(
        10,
        description="A deterministic sample of this many runs (chosen from the seed and the "
        "run ids alone) keeps its detail.",
    )
    others_rate_Hz: Positive | None = Field(
        None,
        description="Every other run stores its signals.parquet at this rate [Hz] (every n-th "
        "sample); none: it stores no signals, only its record.",
    )
    envelopes: bool = Field(
        True,
        description="Per signal and time, the min, p5, p50, p95 and max over the runs "
        "(envelopes.parquet, the campaign's recording and page).",
    )
    envelope_rate_Hz: Positive = Field(
        100.0, description="Time bins of the envelopes per second [Hz]."
    )
    envelope_sample_runs: Annotated[int, Field(ge=1, le=10_000)] = Field(
        500,
        description="The percentiles are exact over a deterministic sample of this many runs "
        "(all runs when fewer); min and max are over every run.",
    )


class ExecutionSpec(StrictModel):
    """Where the runs execute (`qualify run --executor/--scheduler` override it)."""

    executor: Literal["local", "dask"] = Field(
        "local", description="local: worker processes on this machine; dask: a Dask cluster."
    )
    scheduler: str | None = Field(
        None,
        pattern=r"^(tcp|tls|inproc|ucx)://\S+$",
        description="Dask scheduler address, e.g. tcp://10.0.0.5:8786; none: a LocalCluster.",
    )


class SineTorqueReference(StrictModel):
    """A sinusoidal torque reference tracked directly, e.g. for double-ten tests (the load
    axis's `torque_reference` choice in a campaign that also has loads)."""

    type: Literal["sine"] = Field("sine", description="`sine`, the only kind (may be left out).")
    amplitude_Nm: Positive = Field(10.0, description="Amplitude of the torque reference [Nm].")
    frequency_Hz: Positive = Field(10.0, description="Frequency [Hz].")
    offset_Nm: Finite = Field(0.0, description="Constant added to the reference [Nm].")


class WindowSpec(StrictModel):
    """Evaluation window: from start_s to end_s (default: to the end)."""

    start_s: NonNegative = Field(0.0, description="Start of the window [s].")
    end_s: Positive | None = Field(None, description="End of the window [s]; none: the run's end.")


def _limit_in_the_metric_unit(schema: dict[str, Any]) -> None:
    """JSON Schema: a string limit is a number and a unit of the metric's kind (the check of
    ``_limit_has_the_metric_unit``), for the metrics known when the schema is written."""
    by_kind: dict[tuple[str, ...], list[str]] = {}
    for metric in METRICS.values():
        if metric.unit in UNITS:
            by_kind.setdefault(tuple(units_of_kind(metric.unit)), []).append(metric.name)
    schema["allOf"] = [
        {
            "if": given_in_json("metric", {"enum": names}),
            "then": {"properties": {"limit": _quantity(units)}},
        }
        for units, names in by_kind.items()
    ]


def _quantity(units: Any) -> dict[str, Any]:
    """JSON Schema: a number, or a string "number unit" in one of ``units``."""
    return {"anyOf": [{"type": "number"}, {"type": "string", "pattern": quantity_pattern(units)}]}


def _tolerance_in_the_signal_unit(schema: dict[str, Any]) -> None:
    """JSON Schema: a baseline's ``abs_tol`` is a number >= 0 or, for a signal in a unit
    that others convert to, a string in a unit of that kind (the check of
    ``BaselineSpec._tolerance_in_the_signal_unit``)."""
    rules = []
    for unit in BASELINE_UNITS:
        allowed: list[dict[str, Any]] = [{"type": "number", "minimum": 0}]
        if unit in UNITS:
            allowed.append({"type": "string", "pattern": quantity_pattern(units_of_kind(unit))})
        rules.append(
            {
                "if": given_in_json("signal", {"type": "string", "pattern": rf"_{unit}$"}),
                "then": {"properties": {"abs_tol": {"anyOf": allowed}}},
            }
        )
    schema["allOf"] = rules


class BaselineSpec(StrictModel):
    """A baseline criterion: a signal of each run against the same run (same run id) of an
    accepted baseline, within a band (see docs/baselines.md)."""

    model_config = ConfigDict(json_schema_extra=_tolerance_in_the_signal_unit)

    folder: Path = Field(
        description="The baseline's folder (made by `qualify baseline accept`), relative to "
        "this campaign file."
    )
    signal: str = Field(
        description="The signal column compared, its name ending in its unit: "
        f"{', '.join(f'`_{u}`' for u in BASELINE_UNITS)} (e.g. `torque_meas_Nm`, "
        "`theta_a_meas_rad`; the columns are listed in docs/outputs.md).",
        json_schema_extra={"pattern": rf"_(?:{'|'.join(BASELINE_UNITS)})$"},
    )
    abs_tol: float | str = Field(
        0.0,
        description="Absolute tolerance in the signal's unit: a number, or a string with a "
        "unit of the same kind (`0.05 Nm`, `0.1 deg`).",
        json_schema_extra=lambda schema: schema.update(_quantity(UNITS)),
    )
    rel_tol_pct: NonNegative = Field(
        0.0,
        description="Relative tolerance in % of the baseline's magnitude at each sample; the "
        "band takes the larger of the two tolerances.",
    )
    time_tol_s: NonNegative = Field(
        0.0,
        description="Time tolerance [s]: the band at t spans the baseline's band over "
        "t +- time_tol_s (its smallest lower and largest upper edge there).",
    )

    @field_validator("signal")
    @classmethod
    def _signal_with_a_unit(cls, value: str) -> str:
        if signal_unit(value) is None:
            endings = ", ".join(f"_{u}" for u in BASELINE_UNITS)
            raise ValueError(f"expected a signal whose name ends in its unit ({endings})")
        return value

    @field_validator("abs_tol")
    @classmethod
    def _tolerance_in_the_signal_unit(cls, value: float | str, info: Any) -> float | str:
        signal = info.data.get("signal")
        if signal is not None:
            unit = signal_unit(signal)
            if isinstance(value, str) and unit not in UNITS:
                raise ValueError(f"expected a number in {unit} (no other unit converts to it)")
            try:
                number = to_unit(value, unit)
            except QuantityError as exc:
                raise ValueError(str(exc)) from None
            if not number >= 0.0:
                raise ValueError(f"expected a tolerance >= 0, got {value!r}")
        return value

    def settings(self) -> dict[str, Any]:
        """Signal and tolerances in SI (``rel_tol`` a fraction), as a run's criterion has them."""
        return {
            "signal": self.signal,
            "abs_tol": to_unit(self.abs_tol, signal_unit(self.signal)),
            "rel_tol": self.rel_tol_pct / 100.0,
            "time_tol_s": self.time_tol_s,
        }


def _criterion_rules(schema: dict[str, Any]) -> None:
    """JSON Schema: a metric and its limit, or a baseline (and then no metric, limit or
    reading: ``CriterionSpec._baseline_sets_metric_and_limit``)."""
    _limit_in_the_metric_unit(schema)
    schema["required"] = ["id"]
    schema["allOf"].append(
        {
            "if": given_in_json("baseline", {"type": "object"}),
            "then": {"properties": dict.fromkeys(_NOT_WITH_BASELINE, False)},
            "else": {"required": ["metric", "limit"]},
        }
    )


def _reading_as_written(schema: dict[str, Any]) -> None:
    """JSON Schema: ``reading: true`` unquoted (YAML's boolean) is the true values too."""
    schema.pop("type", None)
    schema["enum"] = ["measured", "true", True]


_NOT_WITH_BASELINE = ("metric", "limit", "reading")


class CriterionSpec(StrictModel):
    """One requirement: a metric over a window against a limit, or a signal against its
    baseline."""

    model_config = ConfigDict(json_schema_extra=_criterion_rules)

    id: Identifier = Field(description="Criterion id, unique in the campaign (e.g. TT-1).")
    requirement: str = Field("", description="Reference to the requirement it verifies.")
    metric: MetricName = Field(
        description="What is measured; see the metric table. Required, unless `baseline` "
        "is given (then left out)."
    )
    limit: float | str = Field(
        description="Limit in the metric's unit: a number, or a string with a unit of the "
        f"same kind (`2 Nm`, `0.5 deg`, `1 %`; units: {', '.join(UNITS)}). Required, unless "
        "`baseline` is given (then left out).",
        json_schema_extra=lambda schema: schema.update(_quantity(UNITS)),
    )
    baseline: BaselineSpec | None = Field(
        None,
        description="Instead of metric and limit: compare a signal with the same run of an "
        "accepted baseline; the value is the worst excess beyond the band, in the signal's "
        "unit (0 passes).",
    )
    window: WindowSpec = Field(
        default_factory=WindowSpec, description="The part of the run judged; default: all of it."
    )
    reading: Literal["measured", "true"] = Field(
        "measured",
        description="Judge what the rig measures (torque flange, actuator-side encoder), as a "
        "real rig would, or the simulated plant's true values (`true`: for characterising "
        "the model, not for a verdict on hardware).",
        json_schema_extra=_reading_as_written,
    )
    applies_to: dict[str, Any] = Field(
        default_factory=dict,
        description="Judge only the runs of these matrix choices (every run by default): each "
        "key a selector axis (`profile`, `load`, `controller`), a parameter axis of the "
        "matrix or `measured` (names of logs), its value one choice or a list of them, e.g. "
        "`{load: torque_reference}`, "
        "`{controller: [afsmc, smc]}`. A run is judged when it matches every key.",
    )
    min_yield_pct: Annotated[float, Field(gt=0.0, le=100.0)] | None = Field(
        None,
        description="Monte Carlo: the campaign passes this criterion when at least this "
        "share of runs does (instead of every run): the observed share, or its lower "
        "confidence bound when `yield_confidence` is given.",
    )
    yield_confidence: Annotated[float, Field(gt=0.0, lt=1.0)] | None = Field(
        None,
        description="Judge `min_yield_pct` on the one-sided Clopper-Pearson lower bound of "
        "the yield at this confidence (e.g. 0.95) instead of on the observed yield; without "
        "`min_yield_pct` it only sets the confidence of the bound the report shows "
        "(default 0.95).",
    )

    @field_validator("reading", mode="before")
    @classmethod
    def _true_as_yaml_writes_it(cls, value: Any) -> Any:
        """``reading: true`` unquoted is YAML's boolean; it means the true values."""
        return "true" if value is True else value

    @model_validator(mode="before")
    @classmethod
    def _baseline_sets_metric_and_limit(cls, data: Any) -> Any:
        """A baseline criterion's metric is its signal unit's baseline excess, its limit 0;
        a criterion without a baseline names a metric (not a baseline one) and a limit."""
        if not isinstance(data, dict):
            return data
        if data.get("baseline") is None:
            if data.get("metric") in BASELINE_METRICS:
                raise ValueError(
                    f"metric: {data['metric']} is a baseline criterion's value: give "
                    "baseline: {folder, signal, ...} instead of metric and limit"
                )
            return data
        given = [key for key in _NOT_WITH_BASELINE if key in data]
        if given:
            raise ValueError(
                f"{given[0]}: a baseline criterion judges its signal's worst excess beyond "
                f"the baseline's band against 0: leave out {', '.join(given)}"
            )
        signal = data["baseline"].get("signal") if isinstance(data["baseline"], dict) else None
        # a signal without a unit fails the baseline's own validation, which says why; the
        # first unit stands in for it, so that no "metric: required" joins that message
        unit = (signal_unit(signal) if isinstance(signal, str) else None) or BASELINE_UNITS[0]
        return {**data, "metric": baseline_metric(unit), "limit": 0.0}

    @field_validator("limit")
    @classmethod
    def _limit_has_the_metric_unit(cls, value: float | str, info: Any) -> float | str:
        metric = info.data.get("metric")
        if metric is not None:
            try:
                number = to_unit(value, METRICS[metric].unit)
            except QuantityError as exc:
                raise ValueError(str(exc)) from None
            if not math.isfinite(number):
                raise ValueError(f"expected a finite limit, got {value!r}")
        return value

    @property
    def limit_value(self) -> float:
        """The limit in the metric's unit."""
        return to_unit(self.limit, METRICS[self.metric].unit)


def _alternatives(*groups: tuple[str, ...]) -> list[dict[str, Any]]:
    """JSON Schema: for ``oneOf``, each group of keys given as numbers (not null)."""
    return [
        {"required": list(keys), "properties": {key: {"type": "number"} for key in keys}}
        for keys in groups
    ]


_NORMAL_ONLY, _UNIFORM_ONLY = ("sigma", "sigma_pct"), ("low", "high", "spread_pct")
NULL = {"type": "null"}


class Dispersion(StrictModel):
    """A random dispersion of one numeric parameter around its nominal value.

    normal: ``sigma`` (absolute, the parameter's unit) or ``sigma_pct`` (of the
    nominal), truncated at ``clip_sigma`` standard deviations. uniform:
    ``low``/``high`` (absolute) or ``spread_pct`` (nominal +- spread).
    """

    # JSON Schema: the keys of each distribution, as `_complete` checks them (but high > low)
    model_config = ConfigDict(
        json_schema_extra={
            "allOf": [
                {
                    "if": given_in_json("distribution", {"const": "normal"}),
                    "then": {
                        "oneOf": _alternatives(("sigma",), ("sigma_pct",)),
                        "properties": dict.fromkeys(_UNIFORM_ONLY, NULL),
                    },
                },
                {
                    "if": given_in_json("distribution", {"const": "uniform"}),
                    "then": {
                        "oneOf": _alternatives(("low", "high"), ("spread_pct",)),
                        "properties": dict.fromkeys(_NORMAL_ONLY, NULL),
                    },
                },
            ]
        }
    )

    distribution: Literal["normal", "uniform"] = Field(
        description="normal (give sigma or sigma_pct) or uniform (give low and high, or "
        "spread_pct)."
    )
    sigma: Positive | None = Field(
        None, description="Normal: standard deviation, in the parameter's unit."
    )
    sigma_pct: Positive | None = Field(
        None, description="Normal: standard deviation in % of the nominal value."
    )
    clip_sigma: Positive = Field(
        3.0, description="Normal: draws are truncated at this many standard deviations."
    )
    low: Finite | None = Field(None, description="Uniform: lower bound, in the parameter's unit.")
    high: Finite | None = Field(
        None, description="Uniform: upper bound, in the parameter's unit (above low)."
    )
    spread_pct: Positive | None = Field(
        None, description="Uniform: nominal +- this % of the nominal value."
    )

    @model_validator(mode="after")
    def _complete(self) -> Dispersion:
        if self.distribution == "normal":
            given = [self.sigma is not None, self.sigma_pct is not None]
            if sum(given) != 1:
                raise ValueError("a normal dispersion needs exactly one of sigma, sigma_pct")
            if self.low is not None or self.high is not None or self.spread_pct is not None:
                raise ValueError("low, high and spread_pct belong to uniform dispersions")
        else:
            absolute = self.low is not None and self.high is not None
            if absolute == (self.spread_pct is not None):
                raise ValueError("a uniform dispersion needs low and high, or spread_pct")
            if absolute and self.high <= self.low:
                raise ValueError(f"high ({self.high}) must exceed low ({self.low})")
            if self.sigma is not None or self.sigma_pct is not None:
                raise ValueError("sigma and sigma_pct belong to normal dispersions")
        return self


class MonteCarloSpec(StrictModel):
    """Monte Carlo: this many runs per matrix point, each with its own dispersed parameters."""

    runs: Annotated[int, Field(ge=1, le=100_000)] = Field(
        description="Draws per matrix point (1 to 100000), each with its own seed."
    )
    dispersions: dict[str, Dispersion] = Field(
        min_length=1,
        description="Parameter path (e.g. `rig.shaft.stiffness_Nm_per_rad`).",
        json_schema_extra={"propertyNames": {"pattern": PARAMETER_PATH}},
    )
    invalid_draws: Literal["error", "redraw"] = Field(
        "error",
        description="A draw whose values break a constraint between parameters (a friction's "
        "static torque below its Coulomb torque): `error` names the run and its values; "
        "`redraw` draws that run's values again from the same stream (deterministic; it "
        "truncates the joint distribution to what the rig accepts).",
    )


def _campaign_rules(schema: dict[str, Any]) -> None:
    """JSON Schema: the checks of ``Campaign._consistent`` (and of the cost estimate) a schema
    can state: which sections go together. The others (unique criterion ids, names in the
    matrix that exist, parameter paths and values, files) only ``qualify validate`` checks."""
    double_ten = [name for name in METRICS if name.startswith("double_ten")]
    has_profiles = given_in_json("profiles", NON_EMPTY_MAPPING)
    has_logs = given_in_json("measured", NON_EMPTY_MAPPING)

    def some_criterion(schema: dict[str, Any]) -> dict[str, Any]:
        return given_in_json("criteria", {"type": "array", "contains": schema})

    schema["allOf"] = [
        {  # the load axis's name for the torque reference
            "if": given_in_json("torque_reference", {"type": "object"}),
            "then": {"properties": {"loads": {"properties": {LOAD_REFERENCE: False}}}},
        },
        {"if": given_in_json("loads", NON_EMPTY_MAPPING), "then": has_profiles},
        # if/else, not anyOf or not: jsonschema writes their messages with the repr of the
        # whole document, which for a YAML alias bomb takes minutes
        {  # profiles or logs unless locked
            "if": given_in_json("actuator", {"const": "locked"}),
            "else": {"if": has_logs, "else": has_profiles},
        },
        {  # a duration when neither gives the runs a length
            "if": has_profiles,
            "else": {
                "if": has_logs,
                "else": given_in_json(
                    "simulation", given_in_json("duration_s", {"type": "number"})
                ),
            },
        },
        {
            "if": some_criterion(given_in_json("metric", {"enum": double_ten})),
            "then": given_in_json("torque_reference", {"type": "object"}),
        },
        {
            "if": some_criterion(given_in_json("min_yield_pct", {"type": "number"})),
            "then": given_in_json("monte_carlo", {"type": "object"}),
        },
    ]


class Campaign(StrictModel):
    """A qualification campaign."""

    model_config = ConfigDict(json_schema_extra=_campaign_rules)

    campaign: CampaignInfo = Field(description="Name, description, unit under test.")
    seed: Annotated[int, Field(ge=0, lt=2**63)] = Field(
        0,
        description=(
            "Campaign seed: each run derives its own from it, its Monte Carlo draw and its run id."
        ),
    )
    rig: RigSpec = Field(
        default_factory=RigSpec, description="The rig's parameters (the seed's by default)."
    )
    actuator: Literal["coupled", "locked", "prescribed"] = Field(
        "coupled",
        description="coupled: the actuator under test follows the profile with its servo; "
        "locked: theta_a = 0; prescribed: theta_a is the profile exactly.",
    )
    simulation: SimulationSpec = Field(
        default_factory=SimulationSpec, description="Control rate, step, duration, storage."
    )
    logging: LoggingSpec = Field(default_factory=LoggingSpec, description="Rerun recordings.")
    execution: ExecutionSpec = Field(
        default_factory=ExecutionSpec, description="Local processes or a Dask cluster."
    )
    keep: KeepSpec = Field(
        default_factory=KeepSpec,
        description="Which runs keep full-rate signals, recording and page (all of a small "
        "campaign; above `all_up_to` runs, the failing, the worst and a sample).",
    )
    profiles: dict[Identifier, ProfileSpec] = Field(
        default_factory=dict,
        description="Named flight profiles (selected by the matrix).",
        json_schema_extra=NAMES_ONLY,
    )
    loads: dict[Identifier, LoadSpec] = Field(
        default_factory=dict,
        description="Named load calculators (selected by the matrix).",
        json_schema_extra=NAMES_ONLY,
    )
    torque_reference: SineTorqueReference | None = Field(
        None,
        description="A sinusoidal torque reference tracked directly (double-ten); with loads "
        "too, one more choice of the load axis, named `torque_reference`.",
    )
    controllers: dict[Identifier, ControllerSpec] = Field(
        min_length=1,
        description="Named torque controllers (selected by the matrix).",
        json_schema_extra=NAMES_ONLY,
    )
    criteria: list[CriterionSpec] = Field(
        min_length=1, description="The requirements every run is judged against."
    )
    matrix: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(
        default_factory=dict,
        description="Axes of the run matrix: `profile`, `load`, `controller` (lists of names) "
        "or a parameter path (a list of values).",
        json_schema_extra={
            "properties": {
                axis: {
                    "type": "array",
                    "minItems": 1,
                    "items": {"type": "string"},
                    "description": f"Names of the {group} to run; default: all of them.",
                }
                for axis, group in SELECTOR_AXES.items()
            },
            "propertyNames": {
                "anyOf": [{"enum": list(SELECTOR_AXES)}, {"pattern": PARAMETER_PATH}]
            },
        },
    )
    monte_carlo: MonteCarloSpec | None = Field(
        None, description="Monte Carlo draws per matrix point, with parameter dispersions."
    )
    measured: dict[Identifier, MeasuredSpec] = Field(
        default_factory=dict,
        description="Named rig logs judged as runs (each file a run, after the matrix's); "
        "a campaign with logs and no profiles has only these runs (docs/measured.md).",
        json_schema_extra=NAMES_ONLY,
    )

    @property
    def simulates(self) -> bool:
        """Whether the campaign has simulated runs: a campaign of logs alone has none."""
        return not self.measured or bool(self.profiles)

    @model_validator(mode="after")
    def _consistent(self) -> Campaign:
        ids = [c.id for c in self.criteria]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ValueError(f"criteria: duplicate id(s) {', '.join(duplicates)}")
        if self.loads and not self.profiles:
            raise ValueError(
                "loads: a load is calculated from the actuator's angle, which follows a "
                "profile: give at least one profile"
            )
        if self.actuator != "locked" and not self.profiles and not self.measured:
            raise ValueError(
                f"actuator: the {self.actuator} actuator follows a profile: give at least one "
                "profile (or actuator: locked)"
            )
        if self.torque_reference is not None and LOAD_REFERENCE in self.loads:
            raise ValueError(
                f"loads.{LOAD_REFERENCE}: the name is the campaign's torque_reference on the "
                "load axis: name the load otherwise"
            )
        for axis, group in SELECTOR_AXES.items():
            for name in self.matrix.get(axis, []):
                if not isinstance(name, str):  # a mapping or a list is no name (nor hashable)
                    raise ValueError(
                        f"matrix.{axis}: expected names of {group}, got {cell_text(name)}"
                    )
                self._check_name(f"matrix.{axis}", axis, name)
        for axis in self.matrix:
            if axis not in SELECTOR_AXES:
                self._check_path(f"matrix.{axis}", axis, "profile, load, controller or ")
        for path in self.monte_carlo.dispersions if self.monte_carlo else ():
            self._check_path(f"monte_carlo.dispersions.{path}", path)
        for i, criterion in enumerate(self.criteria):
            self._check_selection(f"criteria[{i}].applies_to", criterion.applies_to)
        needs_sine = [i for i, c in enumerate(self.criteria) if c.metric.startswith("double_ten")]
        if needs_sine and self.torque_reference is None:
            raise ValueError(
                f"criteria[{needs_sine[0]}].metric: double-ten metrics need a torque_reference"
            )
        if self.monte_carlo is None and any(c.min_yield_pct for c in self.criteria):
            raise ValueError("criteria: min_yield_pct needs a monte_carlo section")
        return self

    def _names(self, axis: str) -> list[str]:
        """The names a selector axis may hold: its group's, and on the load axis the
        torque reference's when the campaign has one."""
        names = list(getattr(self, SELECTOR_AXES[axis]))
        if axis == "load" and self.torque_reference is not None:
            names.append(LOAD_REFERENCE)
        return names

    def _check_name(self, where: str, axis: str, name: str) -> None:
        names = self._names(axis)
        if name not in names:
            known = ", ".join(names) or "none"
            raise ValueError(
                f"{where}: no {axis} named {name!r}{did_you_mean(name, names)} (defined: {known})"
            )

    def _check_path(self, where: str, path: str, besides: str = "") -> None:
        """A parameter path starts with a part of a run, or names one profile, load or
        controller (``profiles.<name>.``)."""
        root, _, rest = path.partition(".")
        if root in NAMED_ROOTS:
            name, _, inside = rest.partition(".")
            if not inside:
                raise ValueError(f"{where}: expected {root}.<name>.<parameter>")
            self._check_name(where, NAMED_ROOTS[root], name)
            return
        if root not in PARAMETER_ROOTS:
            roots = ", ".join([*PARAMETER_ROOTS, *(f"{g}.<name>" for g in NAMED_ROOTS)])
            raise ValueError(
                f"{where}: expected {besides}a parameter path starting with one of {roots}"
            )

    def _check_selection(self, where: str, selection: dict[str, Any]) -> None:
        """``applies_to``: keys are selector axes or the matrix's parameter axes, values
        among that axis's choices."""
        for key, wanted in selection.items():
            values = wanted if isinstance(wanted, list) else [wanted]
            if key == "measured":
                for name in values:
                    if name not in self.measured:
                        known = ", ".join(self.measured) or "none"
                        raise ValueError(
                            f"{where}.measured: no measured logs named {cell_text(name)}"
                            f"{did_you_mean(str(name), self.measured)} (defined: {known})"
                        )
            elif key in SELECTOR_AXES:
                for name in values:
                    if not isinstance(name, str):
                        raise ValueError(f"{where}.{key}: expected names, got {cell_text(name)}")
                    self._check_name(f"{where}.{key}", key, name)
            elif key in self.matrix:
                for value in values:
                    if value not in self.matrix[key]:
                        raise ValueError(
                            f"{where}.{key}: {cell_text(value)} is not a value of matrix.{key} "
                            f"({', '.join(cell_text(v) for v in self.matrix[key])})"
                        )
            else:
                axes = [*SELECTOR_AXES, *(k for k in self.matrix if k not in SELECTOR_AXES)]
                axes += ["measured"] if self.measured else []
                raise ValueError(
                    f"{where}: no axis {key!r}{did_you_mean(key, axes)}; expected one of "
                    f"{', '.join(axes)}"
                )
