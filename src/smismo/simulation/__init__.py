"""The closed-loop simulator: plant + controller + scenario.

>>> from smismo.control import design, design_model, realise
>>> from smismo.params import SystemParameters
>>> from smismo.scenario import preset
>>> from smismo.trim import find_operating_point
>>> system = SystemParameters()
>>> op = find_operating_point(system, velocity=0.03, external_force=100e3, rod_pressure=20e5)
>>> controller = realise(design("lqi", design_model(op)))
>>> result = simulate(system, controller, preset("thesis-linear"), plant="linear")
>>> result.velocity.shape, bool(abs(result.velocity[1999] - 0.03) < 1e-4), result.label
((20000,), True, 'lqi')
"""

from __future__ import annotations

from smismo.simulation.batch import BatchResult, prepare_batch, simulate_batch
from smismo.simulation.machine import MachineAxis, MachineResult, simulate_machine
from smismo.simulation.result import SIGNALS, SimulationResult
from smismo.simulation.run import PlantKind, simulate, simulate_reference
from smismo.simulation.setup import STEP_LIMIT, run_start, substep_bound

__all__ = [
    "SIGNALS",
    "STEP_LIMIT",
    "BatchResult",
    "MachineAxis",
    "MachineResult",
    "PlantKind",
    "SimulationResult",
    "prepare_batch",
    "run_start",
    "simulate",
    "simulate_batch",
    "simulate_machine",
    "simulate_reference",
    "substep_bound",
]
