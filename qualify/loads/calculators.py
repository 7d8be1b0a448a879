"""Load calculators (seed Figure 1): the torque reference T_r from the flight profile.

Sign convention (``docs/model.md``): a torque that opposes a positive
deflection is negative, so an aerodynamic spring load is T_r = -C theta.

- :class:`ProportionalLoad`: T_r = -C theta, C > 0 given in Nm/deg.
- :class:`HingeMomentLoad`: the fin's aerodynamic hinge moment
  M_h = q S c C_h, with q = (gamma/2) p M^2 from Mach number and ISA pressure,
  or q = rho V^2 / 2 from air speed and ISA density, and C_h either linear,
  C_h = C_h0 + C_h,alpha alpha + C_h,delta delta (coefficients about the hinge
  line), or from a table over Mach and local angle alpha + delta of the
  normal-force coefficient C_N and its centre of pressure x_cp (fractions of
  the chord from the leading edge): C_h = C_N (x_hinge - x_cp).

The input angle theta (or delta) is the commanded one, or the measured one
(the load then follows the actuator's actual deflection, computed in the
control loop). Loads linear in the angle, T_r = A(t) + G(t) theta, support both;
the table is used with the commanded angle.

Validity: quasi-steady aerodynamics (reduced frequency small), attached flow
(|local angle| below about 15 deg for the linear coefficients; the table's
own range otherwise), ISA from -0.5 to 32 km.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
import pandas as pd
from pydantic import Field, PrivateAttr

from qualify.errors import QualifyError
from qualify.fields import Finite, NonNegative, Positive, StrictModel
from qualify.io.tables import read_csv_table
from qualify.loads.atmosphere import GAMMA, density, speed_of_sound, temperature_pressure
from qualify.profiles.base import FlightConditions
from qualify.units import RAD_PER_DEG

if TYPE_CHECKING:  # scipy is imported when a table is read: validating a campaign needs none
    from scipy.interpolate import RectBivariateSpline

AngleSource = Literal["commanded", "measured"]
ANGLE_SOURCE = (
    "The angle the load follows: commanded (the profile's) or measured (the actuator-side "
    "encoder's, in the control loop; not with a hinge-moment table)."
)


class LoadError(QualifyError):
    """A load definition or its table file is invalid."""


def dynamic_pressure(conditions: FlightConditions) -> np.ndarray:
    """q [Pa] from Mach and ISA pressure, or from air speed and ISA density."""
    if conditions.mach is not None:
        _, p = temperature_pressure(conditions.altitude_m)
        return 0.5 * GAMMA * p * conditions.mach**2
    return 0.5 * density(conditions.altitude_m) * conditions.airspeed_m_s**2


def mach_number(conditions: FlightConditions) -> np.ndarray:
    """Mach number, given or from air speed and the ISA speed of sound."""
    if conditions.mach is not None:
        return conditions.mach
    return conditions.airspeed_m_s / speed_of_sound(conditions.altitude_m)


def airspeed(conditions: FlightConditions) -> np.ndarray:
    """True air speed [m/s], given or from Mach and the ISA speed of sound."""
    if conditions.airspeed_m_s is not None:
        return conditions.airspeed_m_s
    return conditions.mach * speed_of_sound(conditions.altitude_m)


class ProportionalLoad(StrictModel):
    """T_r = -C theta: a spring load opposing the deflection (C in Nm/deg, >= 0)."""

    type: Literal["proportional"] = Field(
        "proportional", description="`proportional`: selects this load kind."
    )
    gradient_Nm_per_deg: NonNegative = Field(
        10.0, description="Spring gradient C of T_r = -C theta [Nm/deg]; 0 no load."
    )
    angle_source: AngleSource = Field("commanded", description=ANGLE_SOURCE)

    def linear_terms(self, conditions: FlightConditions) -> tuple[np.ndarray, np.ndarray]:
        """A(t) [Nm] and G(t) [Nm/rad] of T_r = A + G theta."""
        n = conditions.altitude_m.shape
        return np.zeros(n), np.full(n, -self.gradient_Nm_per_deg / RAD_PER_DEG)


class FinGeometry(StrictModel):
    """Planform area, mean chord and hinge-line position of the fin."""

    area_m2: Positive = Field(0.025, description="Planform area S [m^2].")
    chord_m: Positive = Field(0.18, description="Mean chord c [m].")
    hinge_position_frac: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        0.35, description="Hinge line from the leading edge, fraction of chord (table mode)."
    )


class LinearHingeCoefficients(StrictModel):
    """C_h = C_h0 + C_h,alpha alpha + C_h,delta delta, taken about the hinge line."""

    type: Literal["linear"] = Field("linear", description="`linear`: selects these coefficients.")
    C_h0: Finite = Field(0.0, description="C_h at zero alpha and delta [1].")
    C_h_alpha_per_deg: Finite = Field(
        -0.004, description="Slope of C_h in the angle of attack alpha [1/deg]."
    )
    C_h_delta_per_deg: Finite = Field(
        -0.008, description="Slope of C_h in the fin deflection delta [1/deg]."
    )


class HingeTable(StrictModel):
    """C_N and x_cp over Mach and local angle, from a CSV file (a full rectangular grid).

    Columns: ``mach``, ``local_angle_deg``, ``normal_force_coeff``,
    ``center_of_pressure_frac``. Interpolated by bicubic splines (bilinear
    along an axis with fewer than 4 points); held constant outside the grid.
    """

    type: Literal["table"] = Field("table", description="`table`: selects a table file.")
    file: Path = Field(
        description="CSV file with the four columns above; a relative path is relative to the "
        "campaign file."
    )
    _splines: tuple[RectBivariateSpline, RectBivariateSpline, np.ndarray, np.ndarray] | None = (
        PrivateAttr(None)
    )

    def splines(self) -> tuple[RectBivariateSpline, RectBivariateSpline, np.ndarray, np.ndarray]:
        """(C_N spline, x_cp spline, Mach grid, angle grid [rad]); reads the file once."""
        if self._splines is None:
            self._splines = _read_table(self.file)
        return self._splines


def _read_table(
    path: Path,
) -> tuple[RectBivariateSpline, RectBivariateSpline, np.ndarray, np.ndarray]:
    from scipy.interpolate import RectBivariateSpline

    frame = read_csv_table(path, "hinge-moment table", LoadError)
    needed = ["mach", "local_angle_deg", "normal_force_coeff", "center_of_pressure_frac"]
    missing = [c for c in needed if c not in frame.columns]
    if missing:
        raise LoadError(f"{path}: missing column(s) {', '.join(missing)}")
    data = frame[needed].apply(pd.to_numeric, errors="coerce")
    bad = np.flatnonzero(~np.isfinite(data.to_numpy()).all(axis=1))
    if bad.size:
        raise LoadError(f"{path}:{bad[0] + 2}: expected finite numbers in every column")
    machs = np.unique(data.mach)
    angles = np.unique(data.local_angle_deg)
    if len(data) != machs.size * angles.size or data.duplicated(["mach", "local_angle_deg"]).any():
        raise LoadError(
            f"{path}: expected one row per (mach, local_angle_deg) on a full grid of "
            f"{machs.size} x {angles.size} points, got {len(data)} rows"
        )
    if machs.size < 2 or angles.size < 2:
        raise LoadError(f"{path}: expected at least 2 Mach numbers and 2 angles")
    grid = data.sort_values(["mach", "local_angle_deg"])
    shape = (machs.size, angles.size)
    cn = grid.normal_force_coeff.to_numpy().reshape(shape)
    xcp = grid.center_of_pressure_frac.to_numpy().reshape(shape)
    kx, ky = min(3, machs.size - 1), min(3, angles.size - 1)
    angles_rad = angles * RAD_PER_DEG
    return (
        RectBivariateSpline(machs, angles_rad, cn, kx=kx, ky=ky),
        RectBivariateSpline(machs, angles_rad, xcp, kx=kx, ky=ky),
        machs,
        angles_rad,
    )


class HingeMomentLoad(StrictModel):
    """The fin's aerodynamic hinge moment M_h = q S c C_h (see the module docstring)."""

    type: Literal["hinge_moment"] = Field(
        "hinge_moment", description="`hinge_moment`: selects this load kind."
    )
    fin: FinGeometry = Field(default_factory=FinGeometry, description="The fin's geometry.")
    coefficients: LinearHingeCoefficients | HingeTable = Field(
        default_factory=LinearHingeCoefficients,
        discriminator="type",
        description="The hinge-moment coefficient C_h: `linear` in alpha and delta (the "
        "default) or from a `table` of C_N and x_cp.",
    )
    angle_source: AngleSource = Field("commanded", description=ANGLE_SOURCE)

    def _linear_coefficient(self, alpha_rad: np.ndarray) -> tuple[np.ndarray, float]:
        """C_h0 + C_h,alpha alpha [1] and C_h,delta [1/rad] of the linear coefficients."""
        c = self.coefficients
        if not isinstance(c, LinearHingeCoefficients):
            raise LoadError("hinge-moment table loads are not linear in the fin angle")
        return c.C_h0 + c.C_h_alpha_per_deg / RAD_PER_DEG * alpha_rad, c.C_h_delta_per_deg

    def linear_terms(self, conditions: FlightConditions) -> tuple[np.ndarray, np.ndarray]:
        """A(t) [Nm] and G(t) [Nm/rad] of T_r = A + G delta (linear coefficients only)."""
        base, per_deg = self._linear_coefficient(conditions.alpha_rad)
        qSc = dynamic_pressure(conditions) * self.fin.area_m2 * self.fin.chord_m
        return qSc * base, qSc * per_deg / RAD_PER_DEG

    def _table_coefficient(
        self, conditions: FlightConditions, delta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """C_N, the arm x_hinge - x_cp, and the delta-partials (dC_N, d2C_N, dx_cp, d2x_cp)."""
        cn, xcp, machs, angles = self.coefficients.splines()
        mach = np.clip(mach_number(conditions), machs[0], machs[-1])
        local = conditions.alpha_rad + delta
        inside = (local >= angles[0]) & (local <= angles[-1])
        local = np.clip(local, angles[0], angles[-1])
        arm = self.fin.hinge_position_frac - xcp(mach, local, grid=False)
        N = cn(mach, local, grid=False)
        dN = cn(mach, local, dy=1, grid=False) * inside
        ddN = cn(mach, local, dy=2, grid=False) * inside
        dx = xcp(mach, local, dy=1, grid=False) * inside
        ddx = xcp(mach, local, dy=2, grid=False) * inside
        return N, arm, (dN, ddN, dx, ddx)

    def hinge_coefficient(self, conditions: FlightConditions, delta: np.ndarray) -> np.ndarray:
        """C_h at each time, the coefficient of M_h = q S c C_h (for the outputs)."""
        if isinstance(self.coefficients, LinearHingeCoefficients):
            base, per_deg = self._linear_coefficient(conditions.alpha_rad)
            return base + per_deg / RAD_PER_DEG * delta
        N, arm, _ = self._table_coefficient(conditions, delta)
        return N * arm

    def moment(
        self, conditions: FlightConditions, delta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M_h [Nm] and its first two partial derivatives in delta, at each time."""
        if isinstance(self.coefficients, LinearHingeCoefficients):
            A, G = self.linear_terms(conditions)
            return A + G * delta, G, np.zeros_like(G)
        N, arm, (dN, ddN, dx, ddx) = self._table_coefficient(conditions, delta)
        qSc = dynamic_pressure(conditions) * self.fin.area_m2 * self.fin.chord_m
        return (
            qSc * N * arm,
            qSc * (dN * arm - N * dx),
            qSc * (ddN * arm - 2 * dN * dx - N * ddx),
        )


LoadCalculator = ProportionalLoad | HingeMomentLoad
