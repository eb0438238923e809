"""The plant node's parameters (all read only, read at start), from its settings table
(`torque_control_runs.plant_settings.PLANT`): `declare_plant(node, model)` declares them and
refuses a bad value in one line (`TorqueControlError`, exit 2 through `node_runtime.run`);
`declare_torque_limits` the actuator limits, whose default is the scenario's.
"""

from __future__ import annotations

from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control_runs.plant_settings import PLANT, PLANT_BY_NAME
from torque_control_sim.scenarios import scenario_parts

from .params import declare, parameters

# declared by `params.declare_robot` (shared with the trajectory node) and once the scenario
# is built (`declare_torque_limits`)
_ELSEWHERE = ("robot", "joints", "torque_limits")


def declare_plant(node, model: RobotModel) -> dict:
    """The plant's parameters, declared on `node`, checked: {name: value}."""
    names = [s.name for s in PLANT if s.name not in _ELSEWHERE]
    values = declare(node, parameters(names, {"initial_positions": model.neutral().tolist()},
                                      PLANT_BY_NAME))
    for name, value in values.items():
        PLANT_BY_NAME[name].check(value)
    try:  # a scenario, or several joined by +
        scenario_parts(values["scenario"])
    except TorqueControlError as exc:
        raise TorqueControlError(f"scenario: {exc}") from None
    return values


def declare_torque_limits(node, scenario) -> list:
    """`torque_limits` [N m], 1 or n values; default: the scenario's."""
    (value,) = declare(node, parameters(["torque_limits"], {
        "torque_limits": scenario.torque_limits.tolist()}, PLANT_BY_NAME)).values()
    PLANT_BY_NAME["torque_limits"].check(value, scenario.nominal.n)
    return value
