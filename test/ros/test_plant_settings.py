"""The plant node's settings come from its table (`torque_control_runs.plant_settings`): the
node declares exactly those (and rclpy's, the process's), and a value outside a rule is
refused at start with the rule's own message, exit 2."""

import numpy as np
import pytest
from rcl_interfaces.srv import ListParameters
from ros_testing import STARTUP_TIMEOUT
from torque_control import settings
from torque_control_runs.plant_settings import PLANT, PLANT_BY_NAME


@pytest.fixture(scope="module")
def plant(node_processes, probe):
    proc = node_processes.start("plant", params={"mode": "lockstep"})  # idle until matched
    probe.wait_for(lambda: "plant" in probe.node.get_node_names(), STARTUP_TIMEOUT,
                   "the plant node")
    yield proc
    assert node_processes.stop(proc) == 0, node_processes.log(proc)


def test_the_plant_declares_its_settings_table(plant, probe):
    names = set(probe.call(ListParameters, "/plant/list_parameters",
                           ListParameters.Request()).result.names)
    process = {"use_sim_time", "start_type_description_service", "executor",
               "scheduling.fifo_priority", "scheduling.cpus"}
    assert process <= set(settings.OTHER_NODE_PARAMETERS)  # the same as the controller's
    assert names == {s.name for s in PLANT} | process


def beyond(name: str) -> float:
    bounds = PLANT_BY_NAME[name].bounds
    return float(np.nextafter(bounds.upper, np.inf))


BAD = {
    "dt above its bound": ({"dt": beyond("dt")},
                           f"dt: must be {PLANT_BY_NAME['dt'].bounds.text()}, got "
                           f"{beyond('dt')}"),
    "command_timeout above its bound": ({"command_timeout": beyond("command_timeout")},
                                        "command_timeout: must be >= 0.001 and <= 10.0"),
    "an unknown scenario": ({"scenario": "windy"},
                            "scenario: unknown scenario 'windy'; valid names: nominal"),
    "an unknown part of a combined scenario": ({"scenario": "payload+windy"},
                                               "scenario: unknown scenario 'windy'"),
    "a combined scenario twice the same": ({"scenario": "friction+friction"},
                                           "combine distinct scenarios other than nominal"),
    "max_catch_up below 1": ({"max_catch_up": 0}, "max_catch_up"),
}


def test_a_combined_scenario_starts(node_processes, probe):
    """`scenario: payload+friction`: the plant starts with both (its start line says so)."""
    proc = node_processes.start("plant", params={"mode": "lockstep",
                                                 "scenario": "payload+friction"})
    probe.wait_for(lambda: "scenario payload+friction" in node_processes.log(proc),
                   STARTUP_TIMEOUT, "the plant's start line")
    assert node_processes.stop(proc) == 0, node_processes.log(proc)


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_a_value_outside_its_rule_is_refused_at_start(node_processes, case):
    params, reason = BAD[case]
    proc = node_processes.start("plant", params={"mode": "lockstep", **params})
    assert proc.wait(timeout=STARTUP_TIMEOUT) == 2, node_processes.log(proc)
    assert reason in node_processes.log(proc), node_processes.log(proc)
