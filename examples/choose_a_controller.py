"""Choose a controller for your machine: H-infinity and MPC against the thesis' LQI.

Run with ``python examples/choose_a_controller.py``. Edit ``system`` (or load your own
with ``smismo.config.load_config``) and the weights; everything else follows.
"""

from __future__ import annotations

import dataclasses

from smismo.control import design, design_model, realise
from smismo.control.hinf import MixedSensitivityWeights, design_hinf
from smismo.control.margins import loop_margins
from smismo.control.mpc import predictive_controller
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.study.comparison import design_point, summarise

system = SystemParameters()  # the thesis system; put your cylinder, valves and load here
condition = OperatingCondition()  # linearisation point: 0.03 m/s, 100 kN, p_r = 20 bar
scenario = dataclasses.replace(preset("thesis-vertical"), duration=5.0, metrics_step=2.0)
model = design_model(design_point(system, condition, scenario))

controllers = {
    "lqi+aw": realise(design("lqi", model), anti_windup=True),
    "hinf (10 rad/s)": realise(design_hinf(model)),
    "hinf (5 rad/s)": realise(design_hinf(model, MixedSensitivityWeights(bandwidth=(5.0, 5.0)))),
    "mpc+aw": predictive_controller(model, anti_windup=True),
}
header = ("controller", "RMSE v [mm/s]", "RMSE p_r [bar]", "||S_i|| [-]", "PM [deg]")
print(f"{header[0]:<16} {header[1]:>14} {header[2]:>15} {header[3]:>12} {header[4]:>9}")
for name, controller in controllers.items():
    summary = summarise(simulate(system, controller, scenario))
    margins = loop_margins(controller)
    print(
        f"{name:<16} {1e3 * summary.velocity_rmse:14.2f} {summary.rod_pressure_rmse / 1e5:15.3f}"
        f" {margins.input_peak:12.2f} {margins.phase_margin:9.1f}"
    )
