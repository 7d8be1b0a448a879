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

from pydantic import Field, TypeAdapter, field_validator, model_validator

from qualify.campaign.quantities import QuantityError, to_unit
from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop, PidFeedforward, SlidingMode
from qualify.evaluate.criteria import METRICS
from qualify.fields import Finite, NonNegative, Positive, StrictModel
from qualify.io.tables import cell_text
from qualify.loads import HingeMomentLoad, ProportionalLoad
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
ADAPTERS = {  # validate one part of a run specification (expand and the workers use them)
    "controller": TypeAdapter(ControllerSpec),
    "load": TypeAdapter(LoadSpec),
    "profile": TypeAdapter(ProfileSpec),
}
MetricName = Literal[tuple(METRICS)]  # type: ignore[valid-type]
PARAMETER_ROOTS = ("rig", "controller", "load", "profile", "torque_reference")
SELECTOR_AXES = {"profile": "profiles", "load": "loads", "controller": "controllers"}
# A mapping keyed by Identifier: pydantic's JSON Schema gives the name pattern as
# patternProperties, which alone lets any other key through with any value; say it does not.
NAMES_ONLY = {"additionalProperties": False}


class CampaignInfo(StrictModel):
    """Who and what the campaign is about."""

    name: Identifier = Field(description="Campaign id; also the name of its output folder.")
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
    """A sinusoidal torque reference (instead of a load), e.g. for double-ten tests."""

    type: Literal["sine"] = "sine"
    amplitude_Nm: Positive = Field(10.0, description="[Nm]")
    frequency_Hz: Positive = Field(10.0, description="[Hz]")
    offset_Nm: Finite = Field(0.0, description="[Nm]")


class WindowSpec(StrictModel):
    """Evaluation window: from start_s to end_s (default: to the end)."""

    start_s: NonNegative = Field(0.0, description="[s]")
    end_s: Positive | None = Field(None, description="[s]")


class CriterionSpec(StrictModel):
    """One requirement: a metric over a window against a limit."""

    id: Identifier = Field(description="Criterion id, unique in the campaign (e.g. TT-1).")
    requirement: str = Field("", description="Reference to the requirement it verifies.")
    metric: MetricName = Field(description="What is measured; see the metric table.")
    limit: float | str = Field(
        description="Limit in the metric's unit: a number, or a string with a unit "
        "(`2 Nm`, `0.5 deg`, `1 %`)."
    )
    window: WindowSpec = Field(default_factory=WindowSpec)
    reading: Literal["measured", "true"] = Field(
        "measured",
        description="Judge what the rig measures (torque flange, actuator-side encoder), as a "
        "real rig would, or the simulated plant's true values (`true`: for characterising "
        "the model, not for a verdict on hardware).",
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


class Dispersion(StrictModel):
    """A random dispersion of one numeric parameter around its nominal value.

    normal: ``sigma`` (absolute, the parameter's unit) or ``sigma_pct`` (of the
    nominal), truncated at ``clip_sigma`` standard deviations. uniform:
    ``low``/``high`` (absolute) or ``spread_pct`` (nominal +- spread).
    """

    distribution: Literal["normal", "uniform"]
    sigma: Positive | None = None
    sigma_pct: Positive | None = None
    clip_sigma: Positive = 3.0
    low: Finite | None = None
    high: Finite | None = None
    spread_pct: Positive | None = None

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

    runs: Annotated[int, Field(ge=1, le=100_000)]
    dispersions: dict[str, Dispersion] = Field(
        min_length=1, description="Parameter path (e.g. `rig.shaft.stiffness_Nm_per_rad`)."
    )


class Campaign(StrictModel):
    """A qualification campaign."""

    campaign: CampaignInfo = Field(description="Name, description, unit under test.")
    seed: Annotated[int, Field(ge=0, lt=2**63)] = Field(
        0, description="Campaign seed: each run derives its own from it and its index."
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
        None, description="A direct sinusoidal torque reference instead of a load."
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
    )
    monte_carlo: MonteCarloSpec | None = Field(
        None, description="Monte Carlo draws per matrix point, with parameter dispersions."
    )

    @model_validator(mode="after")
    def _consistent(self) -> Campaign:
        ids = [c.id for c in self.criteria]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ValueError(f"criteria: duplicate id(s) {', '.join(duplicates)}")
        if self.loads and self.torque_reference is not None:
            raise ValueError("give loads or a torque_reference, not both")
        if (self.loads or self.actuator != "locked") and not self.profiles:
            raise ValueError(f"actuator {self.actuator!r} and loads need at least one profile")
        for axis, group in SELECTOR_AXES.items():
            for name in self.matrix.get(axis, []):
                if not isinstance(name, str):  # a mapping or a list is no name (nor hashable)
                    raise ValueError(
                        f"matrix.{axis}: expected names of {group}, got {cell_text(name)}"
                    )
                if name not in getattr(self, group):
                    known = ", ".join(getattr(self, group)) or "none"
                    raise ValueError(f"matrix.{axis}: no {axis} named {name!r} (defined: {known})")
        for axis in self.matrix:
            if axis not in SELECTOR_AXES and axis.split(".")[0] not in PARAMETER_ROOTS:
                raise ValueError(
                    f"matrix.{axis}: expected profile, load, controller or a parameter path "
                    f"starting with one of {', '.join(PARAMETER_ROOTS)}"
                )
        for path in self.monte_carlo.dispersions if self.monte_carlo else ():
            if path.split(".")[0] not in PARAMETER_ROOTS:
                raise ValueError(
                    f"monte_carlo.dispersions.{path}: expected a parameter path starting "
                    f"with one of {', '.join(PARAMETER_ROOTS)}"
                )
        needs_sine = [c.id for c in self.criteria if c.metric.startswith("double_ten")]
        if needs_sine and self.torque_reference is None:
            raise ValueError(
                f"criteria {', '.join(needs_sine)}: double-ten metrics need a torque_reference"
            )
        if self.monte_carlo is None and any(c.min_yield_pct for c in self.criteria):
            raise ValueError("criteria: min_yield_pct needs a monte_carlo section")
        return self
