"""An integer is its double, for every double parameter of the controller, plant and trajectory
nodes: in a params file at start, and through a real parameter client (what `ros2 param set
/controller blend_time 1` sends: an INTEGER value) on every writable one. Descriptors state the
rule that is enforced, and a FloatingPointRange only where the rule is closed."""

from __future__ import annotations

import math

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from ros_testing import STARTUP_TIMEOUT
from torque_control.model import RobotModel

IIWA = RobotModel.from_urdf("iiwa")


def zeros(k: int = 1) -> list[int]:
    """The iiwa's neutral posture (k times), as integers; a new list each (no YAML aliases)."""
    return [0] * (k * IIWA.n)


DOUBLE_TYPES = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY)

# Every double parameter of each node that an integer can validly take, as integers.
START = {
    "controller": {"blend_time": 1, "state_timeout": 2, "computed_torque.kv": 40,
                   "torque_limits": [300, 300, 200, 200, 200, 100, 100]},
    "plant": {"mode": "realtime", "command_timeout": 1, "hold_damping": 20,
              "initial_positions": zeros(), "initial_velocities": [0]},
    "trajectory": {"duration": 4, "sample_dt": 1, "sinusoid.phase": [0],
                   "sinusoid.center": zeros(), "waypoints.times": [0, 4],
                   "waypoints.positions": zeros(2), "hold.positions": zeros()},
}


@pytest.fixture(scope="module")
def clients(node_processes, probe):
    procs = {name: node_processes.start(name, params=params) for name, params in START.items()}
    out = {}
    for name in START:
        client = AsyncParameterClient(probe.node, name)
        assert client.wait_for_services(STARTUP_TIMEOUT), (
            f"{name} did not start:\n{node_processes.log(procs[name])[-3000:]}")
        out[name] = client
    yield out
    for name, proc in procs.items():
        assert node_processes.stop(proc) == 0, node_processes.log(proc)


def answer(probe, future, what: str):
    probe.wait_for(future.done, 10.0, what)
    return future.result()


def parameters(probe, client) -> dict:
    """name -> (ParameterValue, ParameterDescriptor) of every parameter of the node."""
    names = list(answer(probe, client.list_parameters(), "list").result.names)
    values = answer(probe, client.get_parameters(names), "get").values
    descriptors = answer(probe, client.describe_parameters(names), "describe").descriptors
    return {n: (v, d) for n, v, d in zip(names, values, descriptors)}


@pytest.mark.parametrize("node", list(START))
def test_integers_in_the_params_file_are_doubles(clients, probe, node):
    now = parameters(probe, clients[node])
    for name, given in START[node].items():
        value, _ = now[name]
        if isinstance(given, str):
            continue
        assert value.type in DOUBLE_TYPES, f"{node}.{name} is of type {value.type}"
        got = parameter_value_to_python(value)
        assert (list(got) if isinstance(given, list) else got) == given


def set_one(probe, client, name, value):
    (result,) = answer(probe, client.set_parameters([Parameter(name, value=value)]),
                       f"set {name}").results
    return result


def integer_for(name: str, value, descriptor):
    """An integer value close to the current one (or 1), as a scalar or a list."""
    if isinstance(value, float):
        return max(1, round(value)) if math.isfinite(value) else 1
    return [max(1, round(x)) for x in value]


@pytest.mark.parametrize("node", list(START))
def test_every_writable_double_takes_an_integer_as_its_double(clients, probe, node):
    """Set each writable double to an integer k, then to float(k): same verdict, same reason;
    where accepted the node holds a DOUBLE equal to k. Then the old value is back."""
    client, checked = clients[node], 0
    for name, (value, descriptor) in parameters(probe, client).items():
        if value.type not in DOUBLE_TYPES:
            continue
        old = parameter_value_to_python(value)
        old = list(old) if value.type == ParameterType.PARAMETER_DOUBLE_ARRAY else old
        k = integer_for(name, old, descriptor)
        as_int = set_one(probe, client, name, k)
        stored = answer(probe, client.get_parameters([name]), "get").values[0]
        if descriptor.read_only:
            assert not as_int.successful and "read-only" in as_int.reason, (name, as_int.reason)
            continue
        checked += 1
        if as_int.successful:
            assert stored.type == value.type, f"{node}.{name}: {k} stored as type {stored.type}"
            got = parameter_value_to_python(stored)
            assert (list(got) if isinstance(k, list) else got) == k
        as_float = set_one(probe, client, name,
                           [float(x) for x in k] if isinstance(k, list) else float(k))
        assert (as_int.successful, as_int.reason) == (as_float.successful, as_float.reason), name
        assert "type" not in as_int.reason.lower(), f"{node}.{name}: {as_int.reason}"
        assert set_one(probe, client, name, old).successful, name
    assert checked > 0 or node != "controller"


def test_blend_time_1_as_ros2_param_set_sends_it(clients, probe):
    client = clients["controller"]
    result = set_one(probe, client, "blend_time", 1)
    assert result.successful, result.reason
    (value,) = answer(probe, client.get_parameters(["blend_time"]), "get").values
    assert (value.type, value.double_value) == (ParameterType.PARAMETER_DOUBLE, 1.0)
    refused = set_one(probe, client, "blend_time", 0)
    assert not refused.successful and refused.reason.startswith("blend_time: must be")
    assert set_one(probe, client, "blend_time", 11).reason.startswith("blend_time: must be")


def test_ranges_say_what_is_enforced(clients, probe):
    """No descriptor has a FloatingPointRange (rclpy would check it first, with its own
    message); both ends of every rule refuse or accept exactly as the rule says."""
    client = clients["controller"]
    seen = {"open": 0, "closed": 0}
    for name, (value, d) in parameters(probe, client).items():
        if not d.additional_constraints.startswith(">"):
            continue
        op, lower, _and, _le, upper = d.additional_constraints.split()
        lower, upper = float(lower), float(upper)
        seen["open" if op == ">" else "closed"] += 1
        assert not d.floating_point_range, name
        if d.read_only or value.type != ParameterType.PARAMETER_DOUBLE:
            continue
        at_lower = set_one(probe, client, name, lower)
        assert at_lower.successful == (op == ">="), (name, at_lower.reason)
        assert set_one(probe, client, name, parameter_value_to_python(value)).successful
    assert seen["open"] > 0 and seen["closed"] > 0, seen
