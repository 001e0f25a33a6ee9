"""The supply's parameters: the pump, its line, the relief valve and the accumulator.

A :class:`Supply` is one of :data:`SUPPLY_KINDS` (the docs' *Supplies* state each
kind's equations):

- ``constant``: the thesis' ideal source, the supply pressure held whatever the flow
  (the default; no states, nothing else below is used);
- ``pressure-compensated``: a variable-displacement pump that destrokes above its set
  point, the supply pressure;
- ``load-sensing``: a variable pump holding ``margin`` over the highest load pressure
  of the axes (through the signal line), up to its cut-off, the supply pressure;
- ``fixed-relief``: a fixed-displacement pump whose excess flow the relief valve
  passes at the supply pressure (the throttling baseline);
- ``accumulator``: a gas accumulator on the line, charged by a fixed pump that cuts
  in and out between two pressures.

The kinds but ``constant`` give the supply line a pressure of its own, with the oil and
hose compliance of ``line_volume`` and a relief valve that cracks at
``relief_pressure`` (at the supply pressure for ``fixed-relief``). The pump's
efficiencies are constants: the shaft power is ``Q_g p_s / eta_hm`` and the delivered
flow ``eta_v Q_g``, with ``Q_g`` the geometric flow.

Examples
--------
>>> Supply(kind="load-sensing").dynamic
True
>>> Supply(kind="gear")
Traceback (most recent call last):
...
smismo.errors.ParameterError: supply.kind = 'gear' is not a supply kind: allowed constant, ...
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Final

from smismo._validated import NON_NEGATIVE, Bound, Validated, format_number, quantity
from smismo.errors import ParameterError
from smismo.units import BAR, LITRE_PER_MINUTE

__all__ = ["SUPPLY_KINDS", "Supply"]

SUPPLY_KINDS: Final = (
    "constant",
    "pressure-compensated",
    "load-sensing",
    "fixed-relief",
    "accumulator",
)
"""The supply models, the thesis' ideal source first (the default)."""
_EFFICIENCY: Final = Bound(0.0, 1.0, False, True)


@dataclass(frozen=True, kw_only=True, slots=True)
class Supply(Validated):
    """The supply line and the tank line (module notes).

    Attributes
    ----------
    kind : str
        One of :data:`SUPPLY_KINDS`.
    supply_pressure : float
        Gauge pressure p_s [Pa]: the constant source's; the set point of the
        pressure-compensated pump, the load-sensing pump's cut-off, the relief setting of
        the fixed pump. The controllers are designed at it.
    tank_pressure : float
        Tank-line gauge pressure p_t [Pa], below p_s.
    pump_flow : float
        The pump's geometric flow at full displacement Q_max [m^3/s].
    volumetric_efficiency, hydromechanical_efficiency : float
        eta_v, eta_hm [-] in (0, 1].
    displacement_time_constant : float
        The variable pump's displacement response [s] (first order).
    regulation_band : float
        Pressure rise over its set point [Pa] at which the variable pump's displacement
        has fallen to zero.
    margin : float
        The load-sensing pump's margin over the highest load pressure [Pa].
    signal_time_constant : float
        The load-sensing signal line's response [s] (first order).
    line_volume : float
        Oil volume of the supply line between the pump and the valves [m^3].
    line_bulk_modulus : float
        Effective bulk modulus of the line, oil and hose compliance together [Pa].
    relief_pressure : float
        Cracking pressure of the line's relief valve [Pa], above p_s (the fixed pump's
        relief cracks at p_s).
    relief_override : float
        Rise above the cracking pressure at which the relief valve passes Q_max [Pa].
    accumulator_volume : float
        The accumulator's gas volume at its precharge [m^3].
    precharge_pressure : float
        The accumulator's gas precharge, gauge [Pa].
    cut_in_pressure, cut_out_pressure : float
        The charging pump starts below the first and stops above the second [Pa].
    gas_index : float
        Polytropic index of the accumulator's gas [-] (1: isothermal, 1.4: adiabatic).
    """

    section: ClassVar[str] = "supply"
    kind: str = field(
        default="constant",
        metadata={
            "doc": "constant, pressure-compensated, load-sensing, fixed-relief or accumulator"
        },
    )
    supply_pressure: float = quantity(210.0 * BAR, "Pa", doc="pump pressure p_s (gauge)")
    tank_pressure: float = quantity(
        3.0 * BAR, "Pa", NON_NEGATIVE, doc="tank-line pressure p_t (gauge), below p_s"
    )
    pump_flow: float = quantity(
        100.0 * LITRE_PER_MINUTE, "m^3/s", doc="geometric flow at full displacement"
    )
    volumetric_efficiency: float = quantity(0.95, "1", _EFFICIENCY, doc="pump eta_v")
    hydromechanical_efficiency: float = quantity(0.92, "1", _EFFICIENCY, doc="pump eta_hm")
    displacement_time_constant: float = quantity(0.05, "s", doc="variable pump's response")
    regulation_band: float = quantity(5.0 * BAR, "Pa", doc="rise over set point to zero stroke")
    margin: float = quantity(15.0 * BAR, "Pa", doc="load-sensing margin")
    signal_time_constant: float = quantity(0.01, "s", doc="load-sensing signal line's response")
    line_volume: float = quantity(2.0e-3, "m^3", doc="supply line's oil volume")
    line_bulk_modulus: float = quantity(7.0e8, "Pa", doc="line's bulk modulus, hose included")
    relief_pressure: float = quantity(230.0 * BAR, "Pa", doc="relief cracking pressure")
    relief_override: float = quantity(10.0 * BAR, "Pa", doc="rise to pass the pump's flow")
    accumulator_volume: float = quantity(4.0e-3, "m^3", doc="gas volume at precharge")
    precharge_pressure: float = quantity(100.0 * BAR, "Pa", doc="gas precharge (gauge)")
    cut_in_pressure: float = quantity(200.0 * BAR, "Pa", doc="charging pump starts below")
    cut_out_pressure: float = quantity(220.0 * BAR, "Pa", doc="charging pump stops above")
    gas_index: float = quantity(1.4, "1", Bound(1.0, 2.0, True, True), doc="gas polytropic index")

    @property
    def dynamic(self) -> bool:
        """Whether the supply line has a pressure of its own (every kind but ``constant``)."""
        return self.kind != "constant"

    def _check_relations(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in SUPPLY_KINDS:
            raise ParameterError(
                f"supply.kind = {self.kind!r} is not a supply kind: allowed "
                f"{', '.join(SUPPLY_KINDS)}"
            )
        p_s = format_number(self.supply_pressure)
        if self.tank_pressure >= self.supply_pressure:
            self._fail("tank_pressure", f"must be below supply.supply_pressure = {p_s} Pa")
        if self.kind in ("constant", "fixed-relief"):
            return
        if self.relief_pressure <= self.supply_pressure:
            self._fail("relief_pressure", f"must be above supply.supply_pressure = {p_s} Pa")
        top = self.supply_pressure + self.regulation_band
        if self.kind in ("pressure-compensated", "load-sensing") and self.relief_pressure <= top:
            self._fail(
                "relief_pressure",
                f"must be above the pump's regulation, supply.supply_pressure + "
                f"supply.regulation_band = {format_number(top)} Pa",
            )
        if self.kind == "accumulator":
            self._check_accumulator()

    def _check_accumulator(self) -> None:
        if not self.precharge_pressure < self.cut_in_pressure:
            cut_in = format_number(self.cut_in_pressure)
            self._fail("precharge_pressure", f"must be below supply.cut_in_pressure = {cut_in} Pa")
        if not self.cut_in_pressure < self.cut_out_pressure:
            cut_out = format_number(self.cut_out_pressure)
            self._fail("cut_in_pressure", f"must be below supply.cut_out_pressure = {cut_out} Pa")
        if not self.cut_out_pressure < self.relief_pressure:
            relief = format_number(self.relief_pressure)
            self._fail("cut_out_pressure", f"must be below supply.relief_pressure = {relief} Pa")
