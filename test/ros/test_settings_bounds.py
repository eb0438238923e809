"""Every bounded live setting of the controller (`torque_control.settings`) at each bound and
just outside it: the live node, through a real SetParameters client, and the core the offline
replay validates with (`Controller.validate`, built from the node's own values) accept and
refuse the same values with the same reason; a value outside the rule is refused with the
rule's own message."""

import math

import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from ros_testing import STARTUP_TIMEOUT
from torque_control import settings
from torque_control.controller import Controller
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control_ros.controller_parameters import ROBOT_PARAMETERS, VALUE_PARAMETERS

LIVE = [s for s in settings.CONTROLLER
        if s.when == "live" and s.bounds is not None and s.kind in ("float", "floats")]


def probes(bounds: settings.Bounds) -> list[float]:
    """The bounds themselves and the nearest doubles beyond (and inside an open one)."""
    low = [bounds.lower, np.nextafter(bounds.lower, -math.inf)]
    if not bounds.lower_inclusive:
        low.append(np.nextafter(bounds.lower, math.inf))
    high = [] if math.isinf(bounds.upper) else [bounds.upper,
                                                np.nextafter(bounds.upper, math.inf)]
    return [float(x) for x in low + high]


@pytest.fixture(scope="module")
def controller(node_processes, probe):
    proc = node_processes.start("controller", params={"controller_type": "computed_torque"})
    probe.wait_for(lambda: "controller" in probe.node.get_node_names(), STARTUP_TIMEOUT,
                   "the controller node")
    yield proc
    assert node_processes.stop(proc) == 0, node_processes.log(proc)


def node_values(probe) -> dict:
    names = [*VALUE_PARAMETERS, *ROBOT_PARAMETERS, *(s.name for s in settings.gain_settings())]
    answer = probe.call(GetParameters, "/controller/get_parameters",
                        GetParameters.Request(names=names))
    assert len(answer.values) == len(names), "GetParameters failed as a whole"
    return {n: parameter_value_to_python(v) for n, v in zip(names, answer.values)}


def node_set(probe, name: str, value) -> tuple[bool, str]:
    (result,) = probe.call(SetParameters, "/controller/set_parameters", SetParameters.Request(
        parameters=[Parameter(name, value=value).to_parameter_msg()])).results
    return result.successful, result.reason


def core_set(core: Controller, name: str, value) -> tuple[bool, str]:
    try:
        core.validate({name: value})
    except TorqueControlError as exc:
        return False, str(exc)
    return True, ""


@pytest.mark.parametrize("setting", LIVE, ids=[s.name for s in LIVE])
def test_node_and_core_agree_at_every_bound(controller, probe, setting):
    values = node_values(probe)
    core = Controller(RobotModel.from_urdf("iiwa"), values)
    original = values[setting.name]
    for x in probes(setting.bounds):
        sent = [x] if setting.kind == "floats" else x
        node_answer = node_set(probe, setting.name, sent)
        assert node_answer == core_set(core, setting.name, sent), (setting.name, x)
        if not setting.bounds.holds(x):
            rule = f"{setting.name}: must be {setting.bounds.text()}, got {sent}"
            assert node_answer == (False, rule)
        if node_answer[0]:  # put it back, for the next probe and the next setting
            assert node_set(probe, setting.name, original) == (True, "")


def test_the_node_declares_the_settings_table(controller, probe):
    """Every parameter the node has is in the table or its short list of others: the table
    is the one place `sim --params-file` and the docs learn the names from."""
    names = set(probe.call(ListParameters, "/controller/list_parameters",
                           ListParameters.Request()).result.names)
    assert names == {*settings.BY_NAME, *settings.OTHER_NODE_PARAMETERS}
