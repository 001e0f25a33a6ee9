"""Parameters of a SMISMO system: frozen, validated, SI units inside.

The defaults of every class are the thesis system (the docs' *The model*), so
``SystemParameters()`` *is* the thesis preset. Each field carries its unit and allowed
range as metadata; the same metadata drives validation, the TOML writer's comments and
the error messages.

Examples
--------
>>> system = SystemParameters()
>>> round(system.cylinder.piston_area, 6)
0.015394
>>> Load(mass=-1.0)
Traceback (most recent call last):
...
smismo.errors.ParameterError: load.mass = -1 kg is out of range: allowed (0, inf)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar, Final

from smismo._validated import ANY, NON_NEGATIVE, POSITIVE, Bound, Validated, quantity
from smismo._validated import format_number as _number
from smismo.errors import ParameterError
from smismo.supply import Supply
from smismo.units import BAR, KILONEWTON, LITRE_PER_MINUTE

__all__ = [
    "ANY",
    "NON_NEGATIVE",
    "POSITIVE",
    "Bound",
    "Cylinder",
    "Fluid",
    "Load",
    "ModelOptions",
    "OperatingCondition",
    "Supply",
    "SystemParameters",
    "Validated",
    "Valve",
    "quantity",
]

_D633_OMEGA_SQUARED: Final = 1.24e5
"""Numerator and constant of the MOOG D633 transfer function, thesis eq. C.1 [rad^2/s^2]."""
_D633_DAMPING_COEFFICIENT: Final = 498.0
"""Coefficient of s in the MOOG D633 transfer function, thesis eq. C.1 [rad/s]."""


@dataclass(frozen=True, kw_only=True, slots=True)
class Cylinder(Validated):
    """Geometry of the differential cylinder.

    Attributes
    ----------
    piston_diameter : float
        Piston (bore) diameter D [m].
    rod_diameter : float
        Rod diameter d [m]; smaller than the piston diameter.
    stroke : float
        Stroke length L [m].
    dead_volume_piston : float
        Piston-side chamber and hose volume at x_p = 0, V_p0 [m^3].
    dead_volume_rod : float
        Rod-side chamber and hose volume at x_p = L, V_r0 [m^3].
    """

    section: ClassVar[str] = "cylinder"
    piston_diameter: float = quantity(0.140, "m", doc="piston (bore) diameter D")
    rod_diameter: float = quantity(0.090, "m", doc="rod diameter d, smaller than D")
    stroke: float = quantity(1.856, "m", doc="stroke length L")
    dead_volume_piston: float = quantity(
        2.5335e-4, "m^3", doc="piston-side chamber + hose volume at x_p = 0, V_p0"
    )
    dead_volume_rod: float = quantity(
        8.5059e-4, "m^3", doc="rod-side chamber + hose volume at x_p = L, V_r0"
    )

    def _check_relations(self) -> None:
        if self.rod_diameter >= self.piston_diameter:
            self._fail(
                "rod_diameter",
                f"must be smaller than cylinder.piston_diameter = "
                f"{_number(self.piston_diameter)} m",
            )

    @property
    def piston_area(self) -> float:
        """Piston-side area A_p = pi/4 D^2 [m^2]."""
        return math.pi / 4.0 * self.piston_diameter**2

    @property
    def rod_area(self) -> float:
        """Rod-side (annulus) area A_r = pi/4 (D^2 - d^2) [m^2]."""
        return math.pi / 4.0 * (self.piston_diameter**2 - self.rod_diameter**2)

    @property
    def area_ratio(self) -> float:
        """Area ratio A_r / A_p [-]."""
        return self.rod_area / self.piston_area

    @property
    def mid_stroke(self) -> float:
        """Piston position at half stroke, L / 2 [m]."""
        return self.stroke / 2.0


@dataclass(frozen=True, kw_only=True, slots=True)
class Valve(Validated):
    """A 4/3 proportional valve metering one chamber (thesis: MOOG D633).

    Attributes
    ----------
    nominal_flow : float
        Nominal flow Q_n at the nominal pressure drop and full opening [m^3/s].
    nominal_pressure_drop : float
        Pressure drop Delta p_n at which Q_n is rated [Pa].
    spool_natural_frequency : float
        Natural frequency of the second-order spool model [rad/s].
    spool_damping_ratio : float
        Damping ratio of the second-order spool model [-].
    """

    section: ClassVar[str] = "valve"
    nominal_flow: float = quantity(40.0 * LITRE_PER_MINUTE, "m^3/s", doc="nominal flow Q_n")
    nominal_pressure_drop: float = quantity(
        35.0 * BAR, "Pa", doc="pressure drop at which Q_n is rated, Delta p_n"
    )
    spool_natural_frequency: float = quantity(
        math.sqrt(_D633_OMEGA_SQUARED), "rad/s", doc="spool model natural frequency"
    )
    spool_damping_ratio: float = quantity(
        _D633_DAMPING_COEFFICIENT / (2.0 * math.sqrt(_D633_OMEGA_SQUARED)),
        "1",
        doc="spool model damping ratio",
    )

    @property
    def flow_gain(self) -> float:
        """Flow gain k_v = Q_n / sqrt(Delta p_n) [m^3/s/Pa^0.5]."""
        return self.nominal_flow / math.sqrt(self.nominal_pressure_drop)


@dataclass(frozen=True, kw_only=True, slots=True)
class PistonValve(Valve):
    """The valve metering the piston-side chamber (see :class:`Valve`)."""

    section: ClassVar[str] = "piston_valve"


@dataclass(frozen=True, kw_only=True, slots=True)
class RodValve(Valve):
    """The valve metering the rod-side chamber (see :class:`Valve`)."""

    section: ClassVar[str] = "rod_valve"


@dataclass(frozen=True, kw_only=True, slots=True)
class Fluid(Validated):
    """Hydraulic oil and its entrained air (thesis eq. 4.9).

    Attributes
    ----------
    bulk_modulus : float
        Bulk modulus of air-free oil beta_0 [Pa].
    air_content : float
        Volume fraction of undissolved air at atmospheric pressure eps_a [-], in [0, 1).
    polytropic_index : float
        Polytropic index of the air [-].
    atmospheric_pressure : float
        Atmospheric pressure p_atm; model pressures are gauge pressures [Pa].
    """

    section: ClassVar[str] = "fluid"
    bulk_modulus: float = quantity(1.6e9, "Pa", doc="bulk modulus of air-free oil beta_0")
    air_content: float = quantity(
        0.01,
        "1",
        Bound(0.0, 1.0, low_closed=True),
        doc="undissolved air volume fraction at atmospheric pressure eps_a, in [0, 1)",
    )
    polytropic_index: float = quantity(1.4, "1", Bound(1.0, 2.0, True, True), doc="of the air")
    atmospheric_pressure: float = quantity(1.0 * BAR, "Pa", doc="p_atm (pressures are gauge)")


@dataclass(frozen=True, kw_only=True, slots=True)
class Load(Validated):
    """The moved inertia, its friction and the cylinder's mounting.

    Attributes
    ----------
    mass : float
        Mass of piston, rod and load m [kg].
    viscous_friction : float
        Viscous friction coefficient B_v [N s/m].
    coulomb_friction : float
        Coulomb friction force F_c [N].
    inclination : float
        Angle of the cylinder axis above the horizontal [rad]: 0 horizontal, pi/2
        vertical with positive motion (extension) upwards.
    gravity : float
        Gravitational acceleration g [m/s^2].
    """

    section: ClassVar[str] = "load"
    mass: float = quantity(12_000.0, "kg", doc="piston, rod and load m")
    viscous_friction: float = quantity(45_000.0, "N s/m", NON_NEGATIVE, doc="B_v")
    coulomb_friction: float = quantity(200.0, "N", NON_NEGATIVE, doc="F_c")
    inclination: float = quantity(
        0.0,
        "rad",
        Bound(-math.pi / 2.0, math.pi / 2.0, True, True),
        doc="cylinder axis above horizontal: 0 horizontal, 1.5707963 vertical (extending up)",
    )
    gravity: float = quantity(9.81, "m/s^2", NON_NEGATIVE, doc="g")

    @property
    def weight_force(self) -> float:
        """Gravity force along the cylinder axis, m g sin(inclination) [N]."""
        return self.mass * self.gravity * math.sin(self.inclination)

    @property
    def vertical(self) -> bool:
        """Whether the cylinder is mounted vertically (extending upwards)."""
        return self.inclination == math.pi / 2.0


@dataclass(frozen=True, kw_only=True, slots=True)
class ModelOptions(Validated):
    """What the thesis model leaves out, made explicit and documented.

    Attributes
    ----------
    laminar_pressure : float
        Width of the laminar region of the orifice law [Pa]: below this pressure
        difference sqrt(|dp|) sign(dp) is replaced by a cubic with the same value and
        slope at the boundary, so the flow derivative stays finite at dp = 0.
    friction_velocity : float
        Width of the Coulomb friction's smoothing [m/s]: below this speed sign(v) is
        replaced by a cubic with the same value and slope at the boundary.
    cavitation_pressure : float
        Absolute pressure below which the effective bulk modulus tapers to zero at
        absolute vacuum [Pa], so that no chamber pressure falls below absolute zero.
        At most the atmospheric pressure, so gauge pressures >= 0 are unaffected.
    end_stop_stiffness : float
        Contact stiffness of the end stops at x_p = 0 and x_p = L [N/m].
    end_stop_damping : float
        Contact damping of the end stops [N s/m] (acts only while pressing).
    spool_dynamics : bool
        Model each valve spool as its second-order response (the docs' *The model*); otherwise the
        opening follows the command at once (the thesis' assumption).
    """

    section: ClassVar[str] = "model"
    laminar_pressure: float = quantity(1.0 * BAR, "Pa", doc="laminar region of the orifice law")
    friction_velocity: float = quantity(1.0e-3, "m/s", doc="smoothing width of sign(v)")
    cavitation_pressure: float = quantity(
        0.1 * BAR, "Pa", doc="absolute pressure below which beta_e tapers to 0 at vacuum"
    )
    end_stop_stiffness: float = quantity(1.0e9, "N/m", doc="end-stop contact stiffness")
    end_stop_damping: float = quantity(5.0e6, "N s/m", NON_NEGATIVE, doc="end-stop damping")
    spool_dynamics: bool = False


@dataclass(frozen=True, kw_only=True, slots=True)
class SystemParameters:
    """A complete SMISMO system; the defaults are the thesis system (the docs' *The model*).

    Attributes
    ----------
    cylinder : Cylinder
    piston_valve : Valve
        The valve metering the piston-side chamber.
    rod_valve : Valve
        The valve metering the rod-side chamber.
    fluid : Fluid
    supply : Supply
    load : Load
    model : ModelOptions
    """

    cylinder: Cylinder = field(default_factory=Cylinder)
    piston_valve: Valve = field(default_factory=PistonValve)
    rod_valve: Valve = field(default_factory=RodValve)
    fluid: Fluid = field(default_factory=Fluid)
    supply: Supply = field(default_factory=Supply)
    load: Load = field(default_factory=Load)
    model: ModelOptions = field(default_factory=ModelOptions)

    def with_mounting(self, *, vertical: bool) -> SystemParameters:
        """Return a copy mounted vertically (extending upwards) or horizontally."""
        inclination = math.pi / 2.0 if vertical else 0.0
        return dataclasses.replace(
            self, load=dataclasses.replace(self.load, inclination=inclination)
        )

    def without_friction(self) -> SystemParameters:
        """Return a copy with viscous and Coulomb friction set to zero."""
        load = dataclasses.replace(self.load, viscous_friction=0.0, coulomb_friction=0.0)
        return dataclasses.replace(self, load=load)


@dataclass(frozen=True, kw_only=True, slots=True)
class OperatingCondition(Validated):
    """Where to linearise: the steady motion the valves are to hold.

    Exactly one of ``rod_pressure`` and ``piston_pressure`` is given; the thesis fixes
    p_r = 20 bar moving outwards and p_p = 80 bar moving inwards. The defaults are the
    thesis' linearisation point (Table 6.11).

    Attributes
    ----------
    velocity : float
        Piston velocity v [m/s], positive extending.
    external_force : float
        External load force F_ext opposing positive motion [N].
    position : float or None
        Piston position x_p [m]; ``None`` means mid-stroke.
    rod_pressure : float or None
        Given rod-side gauge pressure p_r [Pa].
    piston_pressure : float or None
        Given piston-side gauge pressure p_p [Pa].
    """

    section: ClassVar[str] = "operating_point"
    velocity: float = quantity(0.03, "m/s", ANY, doc="piston velocity v, positive extending")
    external_force: float = quantity(
        100.0 * KILONEWTON, "N", ANY, doc="load force F_ext opposing positive motion"
    )
    position: float | None = quantity(
        None, "m", NON_NEGATIVE, doc="x_p (omit for mid-stroke)", optional=True
    )
    rod_pressure: float | None = quantity(
        20.0 * BAR, "Pa", ANY, doc="given p_r (gauge)", optional=True
    )
    piston_pressure: float | None = quantity(
        None, "Pa", ANY, doc="or given p_p (gauge)", optional=True
    )

    def _check_relations(self) -> None:
        if (self.rod_pressure is None) == (self.piston_pressure is None):
            raise ParameterError(
                "operating_point: give exactly one of rod_pressure and piston_pressure"
            )

    def with_given_pressure(
        self, *, rod: float | None = None, piston: float | None = None
    ) -> OperatingCondition:
        """Return a copy whose given chamber pressure is replaced (one of the two) [Pa]."""
        if rod is None and piston is None:
            return self
        return dataclasses.replace(self, rod_pressure=rod, piston_pressure=piston)
