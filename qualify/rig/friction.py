"""Friction on the loading motor: the models, their compiled records and steps, their registry.

Friction is a family of kinds (:mod:`qualify.kinds`), chosen by the rig's
``friction.model``:

**LuGre** (``lugre``, the default; Canudas de Wit, Olsson, Astrom and
Lischinsky, 1995):

    g(v)  = F_c + (F_s - F_c) exp(-(v / v_s)^2)          Stribeck curve
    dz/dt = v - sigma0 |v| z / g(v)                      mean bristle deflection
    T_f   = sigma0 z + sigma1 dz/dt + sigma2 v           friction torque

At constant velocity z settles to g(v) sgn(v) / sigma0, so
T_f = g(v) sgn(v) + sigma2 v. For small motions about rest, T_f ~ sigma0 z with
z ~ displacement: the bristles act as a spring of stiffness sigma0.

**Coulomb + viscous** (``coulomb_viscous``), regularised without stiction:

    T_f = F_c tanh(v / v_e) + B_f v

a smooth sign function of width v_e: no internal state, no breakaway peak,
and below |v| ~ v_e a steep viscous slope F_c / v_e that the substep choice
sees in the linearised plant.

Every model is a validated parameter group (:class:`FrictionModel`), a record
(NamedTuple) and a compiled step ``step(record, v, z) -> (dz/dt, T_f)``: ``v``
is the loading motor's speed and ``z`` the one friction state the plant
carries (``X_Z``, the bristle deflection for LuGre; a stateless model
returns dz/dt = 0 and leaves it at 0). :data:`BUILT_IN` registers them,
:class:`FrictionBundle` and :func:`friction_step` are the kernel's compiled
switch over them: the one place to edit to make a model built in
(``docs/extending.md``).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Literal, NamedTuple

from numba.extending import overload
from pydantic import Discriminator, Field, Tag, ValidationError, model_validator

from qualify.fields import NonNegative, Positive, StrictModel
from qualify.jit import jit
from qualify.kinds import Family, Kind, KindError, make_record

FRICTION = Family("friction", edit_here="qualify/rig/friction.py")

FRICTION_OFF = -1  # the bundle's kind when friction is disabled: no torque, z frozen
LUGRE_KIND = 1
COULOMB_VISCOUS_KIND = 2

# (v / v_s)^2 above which exp(-(v / v_s)^2) < 2e-22 no longer changes g(v) in
# double precision; skipping it avoids libm's slow path for tiny results.
_STRIBECK_EXPONENT_CUTOFF = 50.0


class FrictionModel(StrictModel):
    """Base of the friction models: ``model`` names the kind, ``enabled`` switches it off.

    Subclasses define ``kind`` and ``record`` (class variables), :meth:`parameters`
    and, if the model has a fast mode the plant linearised at rest does not
    show, :meth:`fastest_mode_1_per_s`.
    """

    kind: ClassVar[int]
    record: ClassVar[type]

    enabled: bool = Field(True, description="Switch friction on or off.")

    def parameters(self) -> Any:
        """The record the compiled step reads."""
        raise NotImplementedError

    def fastest_mode_1_per_s(self, max_speed_rad_s: float) -> float:
        """The fastest mode [1/s] this model adds at speeds up to ``max_speed_rad_s``
        beyond what the plant linearised at rest shows (0: none)."""
        return 0.0


# --- LuGre ----------------------------------------------------------------------


class LuGreRecord(NamedTuple):
    """What the compiled LuGre model reads."""

    F_c: float  # Coulomb level [Nm]
    F_s: float  # static level [Nm]
    v_s: float  # Stribeck speed [rad/s]
    sigma0: float  # bristle stiffness [Nm/rad]
    sigma1: float  # bristle damping [Nm s/rad]
    sigma2: float  # viscous friction [Nm s/rad]


class LuGreFriction(FrictionModel):
    """LuGre friction on the loading motor (Canudas de Wit et al. 1995; seed Eq. 8)."""

    model: Literal["lugre"] = Field("lugre", description="Friction model: lugre (the default).")
    coulomb_Nm: Positive = Field(2.7, description="Coulomb friction F_c [Nm] (seed).")
    static_Nm: Positive = Field(3.0, description="Static friction F_s [Nm] (seed).")
    stribeck_velocity_rad_s: Positive = Field(0.001, description="v_s [rad/s] (seed 'alpha').")
    sigma0_Nm_per_rad: Positive = Field(260.0, description="Bristle stiffness [Nm/rad] (seed).")
    sigma1_Nm_s_per_rad: NonNegative = Field(2.5, description="Bristle damping [Nm s/rad].")
    sigma2_Nm_s_per_rad: NonNegative = Field(
        0.022, description="Viscous friction [Nm s/rad] (seed prints it as a second sigma0)."
    )

    kind: ClassVar[int] = LUGRE_KIND
    record: ClassVar[type] = LuGreRecord

    @model_validator(mode="after")
    def _static_at_least_coulomb(self) -> LuGreFriction:
        if self.static_Nm < self.coulomb_Nm:
            raise ValueError(
                f"static_Nm ({self.static_Nm}) must be >= coulomb_Nm ({self.coulomb_Nm})"
            )
        return self

    def parameters(self) -> LuGreRecord:
        """F_c, F_s, v_s and the three sigmas."""
        return make_record(
            LuGreRecord,
            F_c=self.coulomb_Nm,
            F_s=self.static_Nm,
            v_s=self.stribeck_velocity_rad_s,
            sigma0=self.sigma0_Nm_per_rad,
            sigma1=self.sigma1_Nm_s_per_rad,
            sigma2=self.sigma2_Nm_s_per_rad,
        )

    def fastest_mode_1_per_s(self, max_speed_rad_s: float) -> float:
        """The bristle mode sigma0 |v| / F_c at the largest speed (at rest it is 0)."""
        return self.sigma0_Nm_per_rad * max_speed_rad_s / self.coulomb_Nm


@jit
def stribeck(v: float, F_c: float, F_s: float, v_s: float) -> float:
    """Stribeck curve g(v) [Nm]: F_s at rest, F_c at speed."""
    x = (v / v_s) ** 2
    if x > _STRIBECK_EXPONENT_CUTOFF:
        return F_c
    return F_c + (F_s - F_c) * math.exp(-x)


@jit
def lugre(
    v: float,
    z: float,
    F_c: float,
    F_s: float,
    v_s: float,
    sigma0: float,
    sigma1: float,
    sigma2: float,
) -> tuple[float, float]:
    """Bristle rate dz/dt [rad/s] and friction torque T_f [Nm] at velocity v and state z."""
    g = stribeck(v, F_c, F_s, v_s)
    dz = v - sigma0 * abs(v) * z / g
    return dz, sigma0 * z + sigma1 * dz + sigma2 * v


@jit
def lugre_step(r: LuGreRecord, v: float, z: float) -> tuple[float, float]:
    """dz/dt and T_f of the LuGre model."""
    return lugre(v, z, r.F_c, r.F_s, r.v_s, r.sigma0, r.sigma1, r.sigma2)


# --- Coulomb + viscous ------------------------------------------------------------


class CoulombViscousRecord(NamedTuple):
    """What the compiled Coulomb + viscous model reads."""

    F_c: float  # Coulomb level [Nm]
    viscous: float  # B_f [Nm s/rad]
    inverse_smoothing: float  # 1 / v_e [s/rad]


class CoulombViscousFriction(FrictionModel):
    """Coulomb plus viscous friction, T_f = F_c tanh(v / v_e) + B_f v: no stiction, no state."""

    model: Literal["coulomb_viscous"] = Field(
        "coulomb_viscous", description="Friction model: coulomb_viscous."
    )
    coulomb_Nm: Positive = Field(2.7, description="Coulomb friction F_c [Nm] (the seed's).")
    viscous_Nm_s_per_rad: NonNegative = Field(
        0.022, description="Viscous friction B_f [Nm s/rad] (the seed's sigma2)."
    )
    smoothing_velocity_rad_s: Positive = Field(
        0.01,
        description="Width v_e of the tanh sign [rad/s]; below it friction is a viscous slope "
        "F_c / v_e (270 Nm s/rad), which keeps one RK4 substep at 10 kHz on the seed rig.",
    )

    kind: ClassVar[int] = COULOMB_VISCOUS_KIND
    record: ClassVar[type] = CoulombViscousRecord

    def parameters(self) -> CoulombViscousRecord:
        """F_c, B_f and 1 / v_e."""
        return make_record(
            CoulombViscousRecord,
            F_c=self.coulomb_Nm,
            viscous=self.viscous_Nm_s_per_rad,
            inverse_smoothing=1.0 / self.smoothing_velocity_rad_s,
        )


@jit
def coulomb_viscous_step(r: CoulombViscousRecord, v: float, z: float) -> tuple[float, float]:
    """dz/dt (0: no state) and T_f of the Coulomb + viscous model."""
    return 0.0, r.F_c * math.tanh(v * r.inverse_smoothing) + r.viscous * v


# --- the rig's choice, the registry and the compiled switch ------------------------


def _model_of(value: Any) -> str | None:
    if isinstance(value, dict):
        return value.get("model", "lugre")  # a LuGre group written before `model` existed
    return getattr(value, "model", None)


FrictionSpec = Annotated[
    Annotated[LuGreFriction, Tag("lugre")]
    | Annotated[CoulombViscousFriction, Tag("coulomb_viscous")],
    Discriminator(_model_of),
]
"""The rig's ``friction`` group: a model chosen by ``model`` (``lugre`` if absent)."""

FRICTION_MODELS = ("lugre", "coulomb_viscous")  # the tags of FrictionSpec


class FrictionBundle(NamedTuple):
    """What the kernel's built-in friction switch reads: the kind, one record per slot."""

    kind: int
    lugre: LuGreRecord
    coulomb_viscous: CoulombViscousRecord


# kind number, model class, compiled step, slot in FrictionBundle
BUILT_IN = (
    (LUGRE_KIND, LuGreFriction, lugre_step, "lugre"),
    (COULOMB_VISCOUS_KIND, CoulombViscousFriction, coulomb_viscous_step, "coulomb_viscous"),
)


def register_friction(cls: type[FrictionModel], step, slot: str | None = None) -> Kind:
    """Register a friction model class with its compiled step; ``slot`` None: a plug-in."""
    number = cls.__dict__.get("kind")
    owner = f"{cls.__module__}.{cls.__qualname__}"
    if number is None or "model" not in cls.model_fields:
        raise KindError(f"friction {owner}: define the class variable 'kind' and a 'model' field")
    try:
        example = cls().parameters
    except ValidationError:  # required parameters: no defaults to check the record with
        example = None
    name = cls.model_fields["model"].default
    return FRICTION.register(number, name, cls.record, step, slot, owner, example=example)


FRICTION.register_built_ins(BUILT_IN, register_friction, FrictionBundle)


def friction_argument(model: FrictionModel) -> Any:
    """What the kernel receives for the rig's friction: the bundle, or a plug-in's record."""
    if not model.enabled:
        return FRICTION.idle_bundle(FRICTION_OFF)
    return FRICTION.compiled_argument(model.kind, model.parameters())


@jit
def builtin_friction_step(friction: FrictionBundle, v: float, z: float) -> tuple[float, float]:
    """dz/dt and T_f [Nm] of the built-in model of kind ``friction.kind`` (0, 0 when off)."""
    kind = friction.kind
    if kind == LUGRE_KIND:
        return lugre_step(friction.lugre, v, z)
    if kind == COULOMB_VISCOUS_KIND:
        return coulomb_viscous_step(friction.coulomb_viscous, v, z)
    return 0.0, 0.0


def friction_step(friction, v: float, z: float) -> tuple[float, float]:
    """dz/dt and T_f of the model ``friction`` stands for (compiled code only).

    Resolved when the plant is compiled, from the argument's type: the bundle
    goes to :func:`builtin_friction_step`, a plug-in's record to its step.
    """
    raise NotImplementedError("friction_step exists in compiled code only")


@overload(friction_step)
def _friction_step(friction, v, z):
    # Compiled as a function of scalars that LLVM inlines into the plant (no call is left
    # in the loop); numba's own inlining of it (inline="always") trips its SSA checks.
    record = getattr(friction, "instance_class", None)
    if record is FrictionBundle:
        step = builtin_friction_step
    else:
        step = FRICTION.plugin_step(record) if record is not None else None
        if step is None:
            return None  # numba reports that no implementation takes this argument type

    def implementation(friction, v, z):
        return step(friction, v, z)

    return implementation
