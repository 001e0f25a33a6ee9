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

import smismo

DESCRIPTION = "controller.json"


def main(folder: Path) -> None:
    """Export the controller into ``folder`` and check it in the loop."""
    system = smismo.SystemParameters()  # your cylinder, valves and load here
    scenario = smismo.preset("thesis-vertical")
    controller = smismo.build_controller(
        "lqi", system, smismo.OperatingCondition(), scenario, anti_windup=True
    )
    description = smismo.describe(controller)
    description.save(folder / DESCRIPTION)
    code = smismo.generate_c(description, "double")
    written = [
        *smismo.write_c(code, folder),
        smismo.write_structured_text(smismo.generate_structured_text(description), folder),
        smismo.write_fmu(description, folder),
    ]
    print(f"{controller.label}: wrote {folder / DESCRIPTION}")
    for path in written:
        print(f"  {path} ({path.stat().st_size} bytes)")

    own = smismo.simulate(system, controller, scenario)
    again = smismo.simulate(system, smismo.load_controller_file(folder / DESCRIPTION), scenario)
    in_the_loop = smismo.simulate(
        system, smismo.compile_controller(description, code=code), scenario
    )
    print(
        f"velocity RMSE, smismo's controller: {1e3 * smismo.summarise(own).velocity_rmse:.4f} mm/s"
    )
    for name, run in (("description read back", again), ("compiled C in the loop", in_the_loop)):
        difference = np.max(np.abs(run.velocity - own.velocity))
        print(f"  {name}: {1e3 * smismo.summarise(run).velocity_rmse:.4f} mm/s, "
              f"max |dv| = {difference:.1e} m/s")  # fmt: skip


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as temporary:
        main(Path(temporary))
