"""Choose a controller for your machine: H-infinity and MPC against the thesis' LQI.

Run with ``python examples/choose_a_controller.py``. Edit ``system`` (or load your own
with ``smismo.load_config``) and the weights; everything else follows.
"""

from __future__ import annotations

import dataclasses

import smismo

system = smismo.SystemParameters()  # the thesis system; put your cylinder, valves and load here
condition = smismo.OperatingCondition()  # linearisation point: 0.03 m/s, 100 kN, p_r = 20 bar
scenario = dataclasses.replace(smismo.preset("thesis-vertical"), duration=5.0, metrics_step=2.0)
model = smismo.design_model(smismo.design_point(system, condition, scenario))

controllers = {
    "lqi+aw": smismo.realise(smismo.design("lqi", model), anti_windup=True),
    "hinf (10 rad/s)": smismo.realise(smismo.design_hinf(model)),
    "hinf (5 rad/s)": smismo.realise(
        smismo.design_hinf(model, smismo.MixedSensitivityWeights(bandwidth=(5.0, 5.0)))
    ),
    "mpc+aw": smismo.predictive_controller(model, anti_windup=True),
}
header = ("controller", "RMSE v [mm/s]", "RMSE p_r [bar]", "||S_i|| [-]", "PM [deg]")
print(f"{header[0]:<16} {header[1]:>14} {header[2]:>15} {header[3]:>12} {header[4]:>9}")
for name, controller in controllers.items():
    summary = smismo.summarise(smismo.simulate(system, controller, scenario))
    margins = smismo.loop_margins(controller)
    print(
        f"{name:<16} {1e3 * summary.velocity_rmse:14.2f} {summary.rod_pressure_rmse / 1e5:15.3f}"
        f" {margins.input_peak:12.2f} {margins.phase_margin:9.1f}"
    )
