"""Independent metering against coupled metering on a machine's supply: the energy each takes.

:func:`supply_comparison` runs a machine's duty cycle
(:data:`smismo.scenario.machines.MACHINES`) in the ways of :data:`SUPPLY_CASES`: the SMISMO
axes (an LQI each, holding the rod pressure at the scenario's reference) on every supply
kind, the pressure-compensated pump also at the planned pressure
(:func:`~smismo.control.supply_plan.supply_plan`), and the baseline, coupled metering (one
4/3 spool per axis, :func:`~smismo.control.coupled.coupled_lqi`) on load sensing. Each run
gives the energy at the shaft and into the line, each axis' velocity RMSE, the lowest
supply and chamber pressures, and what the energy balance leaves over.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from smismo.control.controller import Controller
from smismo.control.coupled import coupled_lqi
from smismo.control.metered import MODES_SUFFIX
from smismo.control.supply_plan import supply_plan
from smismo.metrics import rmse
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario.machines import AxisDuty, machine_duty
from smismo.simulation.machine import MachineAxis, MachineResult, simulate_machine
from smismo.study.comparison import build_controller
from smismo.study.savings import build_metered
from smismo.supply import Supply

__all__ = ["BASELINE", "SUPPLY_CASES", "SupplyRun", "machine_axes", "supply_comparison"]

SUPPLY_CASES = (
    ("lqi", "constant", False),
    ("lqi", "pressure-compensated", False),
    ("lqi", "pressure-compensated", True),
    ("lqi", "load-sensing", False),
    ("lqi", "fixed-relief", False),
    ("lqi", "accumulator", False),
    ("lqi-coupled", "load-sensing", False),
)
"""The runs of a comparison: ``(controller, supply kind, planned)``; ``lqi-coupled`` is
coupled metering, ``planned`` the pressure-compensated pump's set point planned. A case
may also name ``lqi-modes``, the LQI switching metering modes (:func:`smismo.build_metered`,
``auto``); they are left out here, as their supervisor plans for the nominal supply
pressure (docs: *Supplies*)."""
BASELINE = ("lqi-coupled", "load-sensing", False)
"""The case the others' shaft energy is compared with."""


@dataclass(frozen=True, slots=True)
class SupplyRun:
    """One run of a comparison (SI units).

    Attributes
    ----------
    controller, supply : str
        ``lqi`` (independent metering) or ``lqi-coupled``; the supply's kind.
    planned : bool
        Whether the pressure-compensated pump's set point was planned.
    result : MachineResult
    velocity_rmse : dict of str to float
        Each axis' [m/s] (NaN where its run diverged).
    """

    controller: str
    supply: str
    planned: bool
    result: MachineResult
    velocity_rmse: dict[str, float]

    @property
    def label(self) -> str:
        """``lqi on load-sensing``, ``lqi on pressure-compensated, planned``."""
        return f"{self.controller} on {self.supply}" + (", planned" if self.planned else "")

    @property
    def case(self) -> tuple[str, str, bool]:
        """The run's entry of :data:`SUPPLY_CASES`."""
        return self.controller, self.supply, self.planned

    @property
    def completed(self) -> bool:
        """Whether every axis ran the whole cycle."""
        return all(not axis.diverged for axis in self.result.axes.values())


def machine_axes(
    duty: Sequence[AxisDuty],
    controller: str,
    system: SystemParameters,
    condition: OperatingCondition,
) -> list[MachineAxis]:
    """Each axis of ``duty`` with ``controller``.

    A catalogue name, the same with metering modes (``lqi-modes``), or ``lqi-coupled``.
    """
    axes = []
    for axis in duty:
        scenario = axis.scenario
        built: Controller
        if controller == "lqi-coupled":
            mounted = system.with_mounting(vertical=scenario.vertical)
            built = coupled_lqi(mounted, condition, sample_time=scenario.sample_time)
        elif controller.endswith(MODES_SUFFIX):
            base = controller.removesuffix(MODES_SUFFIX)
            built = build_metered(base, system, condition, scenario, "auto")
        else:
            built = build_controller(controller, system, condition, scenario)
        axes.append(MachineAxis(axis.name, system, built, scenario))
    return axes


def supply_comparison(
    machine: str,
    system: SystemParameters | None = None,
    condition: OperatingCondition | None = None,
    cases: Sequence[tuple[str, str, bool]] = SUPPLY_CASES,
) -> list[SupplyRun]:
    """Run the duty cycle of ``machine`` in each of ``cases`` (module notes).

    ``system``'s supply gives the parameters of every kind (its ``kind`` is each case's);
    ``condition`` is the controllers' linearisation point (the thesis' by default).
    """
    chosen = SystemParameters() if system is None else system
    point = OperatingCondition() if condition is None else condition
    duty = machine_duty(machine)
    supplies = {kind: dataclasses.replace(chosen.supply, kind=kind) for _, kind, _ in cases}
    designed: dict[str, list[MachineAxis]] = {}
    runs = []
    for controller, kind, planned in cases:
        if controller not in designed:
            designed[controller] = machine_axes(duty, controller, chosen, point)
        axes = designed[controller]
        supply = supplies[kind]  # every kind checked before the first run
        plan = _plan(axes, supply) if planned else None
        result = simulate_machine(axes, supply, planned=plan)
        errors = {
            name: math.nan if run.diverged else rmse(run.velocity, run.velocity_reference)
            for name, run in result.axes.items()
        }
        runs.append(SupplyRun(controller, kind, planned, result, errors))
    return runs


def _plan(axes: Sequence[MachineAxis], supply: Supply) -> np.ndarray:
    """The planned supply pressure of the axes' references and loads [Pa]."""
    systems = [
        dataclasses.replace(axis.system, supply=supply).with_mounting(
            vertical=axis.scenario.vertical
        )
        for axis in axes
    ]
    references = [axis.scenario.references() for axis in axes]
    return supply_plan(
        systems,
        np.stack([r[:, 0] for r in references]),
        np.stack([axis.scenario.forces() for axis in axes]),
        np.stack([r[:, 1] for r in references]),
        axes[0].scenario.sample_time,
    )
