"""Put a designed controller on a target: C, Structured Text and an FMU, checked in the loop.

Run with ``python examples/export_to_a_target.py``; it writes into a temporary folder
(``main(Path("my_axis"))`` keeps the files). It designs the thesis' LQI with anti-windup
for the vertical cylinder, writes its description and every target's files, and runs the
compiled C in the loop against the nonlinear plant beside smismo's own controller: the two
trajectories are the same.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from smismo.export import describe
from smismo.export.c_code import generate_c, write_c
from smismo.export.files import DESCRIPTION, load_controller_file
from smismo.export.fmu import model_identifier, write_fmu
from smismo.export.in_the_loop import compile_controller
from smismo.export.structured_text import generate_structured_text, write_structured_text
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.study.comparison import build_controller, summarise


def main(folder: Path) -> None:
    """Export the controller into ``folder`` and check it in the loop."""
    system = SystemParameters()  # your cylinder, valves and load here
    scenario = preset("thesis-vertical")
    controller = build_controller("lqi", system, OperatingCondition(), scenario, anti_windup=True)
    description = describe(controller)
    description.save(folder / DESCRIPTION)
    code = generate_c(description, "double")
    written = [
        *write_c(code, folder),
        write_structured_text(generate_structured_text(description), folder),
        write_fmu(description, folder / f"{model_identifier(description)}.fmu"),
    ]
    print(f"{controller.label}: wrote {folder / DESCRIPTION}")
    for path in written:
        print(f"  {path} ({path.stat().st_size} bytes)")

    own = simulate(system, controller, scenario)
    again = simulate(system, load_controller_file(folder / DESCRIPTION), scenario)
    in_the_loop = simulate(system, compile_controller(description, code=code), scenario)
    print(f"velocity RMSE, smismo's controller: {1e3 * summarise(own).velocity_rmse:.4f} mm/s")
    for name, run in (("description read back", again), ("compiled C in the loop", in_the_loop)):
        difference = np.max(np.abs(run.velocity - own.velocity))
        print(f"  {name}: {1e3 * summarise(run).velocity_rmse:.4f} mm/s, "
              f"max |dv| = {difference:.1e} m/s")  # fmt: skip


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as temporary:
        main(Path(temporary))
