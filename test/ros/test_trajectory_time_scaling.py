"""The trajectory node's `time_scaling` (issue 24): with `limits` it publishes the motion
retimed within `time_scaling.torque_margin` x `torque_limits` and logs the stretch; a runtime
switch with no controller following sends the motion again whole, retimed or not (with one:
`timing_switch`, test/unit/test_timing_switch.py); a bad value is refused with the reason (live:
nothing changes; at start: exit 2 and one line); the node declares exactly its settings
table (`trajectory_settings`)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from ros_testing import LATCHED, STARTUP_TIMEOUT
from rcl_interfaces.srv import ListParameters
from torque_control import trajectory_settings
from torque_control.time_scaling import retime
from torque_control.trajectories import standard_sinusoid
from torque_control_ros.conversions import read_trajectory
from torque_control_runs import contract
from torque_control_sim.scenarios import build_scenario
from trajectory_msgs.msg import JointTrajectory

SATURATION = build_scenario("saturation", "iiwa")
MODEL, LIMITS = SATURATION.nominal, SATURATION.torque_limits
MARGIN = 0.95  # `saturation` puts joint 2's gravity torque at 0.92 of its limit
PARAMS = {"duration": 5.0, "sample_dt": 0.01, "time_scaling": "limits",
          "time_scaling.torque_margin": MARGIN, "torque_limits": LIMITS.tolist()}
STRETCH = re.compile(r"time scaling: stretch ([\d.]+) \(5\.0 s -> ([\d.]+) s\), torque "
                     r"margin 0\.95")


@pytest.fixture(scope="module")
def node(node_processes, probe):
    sent = probe.collect(JointTrajectory, contract.TRAJECTORY_TOPIC, LATCHED)
    proc = node_processes.start("trajectory", params=PARAMS)
    client = AsyncParameterClient(probe.node, "trajectory")
    assert client.wait_for_services(STARTUP_TIMEOUT), node_processes.log(proc)[-3000:]
    probe.wait_for(lambda: sent, STARTUP_TIMEOUT, "the first trajectory")
    yield proc, client, sent
    sent.close()
    assert node_processes.stop(proc) == 0, node_processes.log(proc)


def _received(msg):
    return read_trajectory(msg, MODEL.joint_names, MODEL.limits)[0]


def _set(probe, client, name, value):
    future = client.set_parameters([Parameter(name, value=value)])
    probe.wait_for(future.done, 30.0, f"the answer to {name} = {value!r}")
    return future.result().results[0]


def _next(probe, sent, count):
    probe.wait_for(lambda: len(sent) > count, 30.0, "the motion sent again")
    assert len(sent) == count + 1
    return _received(sent[-1])


def test_limits_publishes_the_retimed_motion_and_logs_the_stretch(node, node_processes,
                                                                   probe):
    proc, _, sent = node
    trajectory = _received(sent[0])
    tau = np.array([MODEL.inverse_dynamics(q, v, a) for q, v, a in
                    zip(trajectory.positions, trajectory.velocities, trajectory.accelerations)])
    # at its points within the bound (1 % for TOPP-RA's grid, test/unit/test_time_scaling.py)
    assert np.all(np.abs(tau).max(axis=0) <= MARGIN * LIMITS * 1.01)
    assert np.all(np.abs(trajectory.velocities) <= MODEL.limits.velocity)
    expected = retime(standard_sinusoid(MODEL, 5.0), MODEL, LIMITS, MARGIN, dt=0.01)
    assert_allclose(trajectory.times, expected.trajectory.times, atol=1e-9)
    assert_allclose(trajectory.positions, expected.trajectory.positions, atol=1e-12)
    probe.wait_for(lambda: STRETCH.search(node_processes.log(proc)), 10.0, "the stretch line")
    stretch, new = map(float, STRETCH.search(node_processes.log(proc)).groups())
    assert stretch == pytest.approx(expected.stretch, abs=5e-3) and stretch > 1.05
    assert new == pytest.approx(trajectory.duration, abs=0.05)


def test_a_runtime_switch_sends_the_motion_again(node, probe):
    _, client, sent = node
    retimed = _received(sent[0])
    assert _set(probe, client, "time_scaling", "none").successful
    plain = _next(probe, sent, 1)
    original = standard_sinusoid(MODEL, 5.0).to_points(0.01)
    assert_allclose(plain.times, original.times, atol=1e-12)
    assert_allclose(plain.positions, original.positions, atol=1e-12)
    assert _set(probe, client, "time_scaling", "limits").successful
    again = _next(probe, sent, 2)
    assert_allclose(again.positions, retimed.positions, atol=1e-12)
    # a new margin retimes again: closer to the limits, a shorter motion
    assert _set(probe, client, "time_scaling.torque_margin", 1.0).successful
    faster = _next(probe, sent, 3)
    assert original.duration < faster.duration < retimed.duration
    assert _set(probe, client, "time_scaling.torque_margin", MARGIN).successful
    _next(probe, sent, 4)


@pytest.mark.parametrize("name, value, reason", [
    ("time_scaling", "fast", "time_scaling: unknown 'fast'; valid names: none, limits"),
    ("time_scaling.torque_margin", 0.0, "time_scaling.torque_margin"),
    ("time_scaling.torque_margin", 1.5, "time_scaling.torque_margin"),
    ("time_scaling.torque_margin", 0.8, "no timing keeps lbr_iiwa_joint_2 within 0.8 x its "
                                        "torque limit: gravity alone needs"),
    ("time_scaling.switch_lead", 0.0, "time_scaling.switch_lead: must be >= 0.001 and <= 60.0"),
])
def test_a_bad_value_is_refused_and_changes_nothing(node, probe, name, value, reason):
    _, client, sent = node
    count = len(sent)
    result = _set(probe, client, name, value)
    assert not result.successful and reason in result.reason, result.reason
    future = client.get_parameters([name])
    probe.wait_for(future.done, 30.0, f"the value of {name}")
    kept = parameter_value_to_python(future.result().values[0])
    assert kept == {"time_scaling": "limits", "time_scaling.torque_margin": MARGIN,
                    "time_scaling.switch_lead": trajectory_settings.DEFAULT_SWITCH_LEAD}[name]
    # nothing was sent for it: the next message is the next accepted change's
    assert _set(probe, client, "time_scaling.torque_margin", 0.96).successful
    assert _next(probe, sent, count).duration < _received(sent[0]).duration
    assert _set(probe, client, "time_scaling.torque_margin", MARGIN).successful
    _next(probe, sent, count + 1)


@pytest.mark.parametrize("params, reason", [
    ({"time_scaling": "fast"}, "time_scaling: unknown 'fast'; valid names: none, limits"),
    ({"time_scaling.torque_margin": 0.8},
     "no timing keeps lbr_iiwa_joint_2 within 0.8 x its torque limit"),
    ({"time_scaling": "limits", "time_scaling.torque_margin": 1.5},
     "time_scaling.torque_margin"),
    ({"motion": "jump"}, "motion: unknown motion 'jump'; valid names: sinusoid, waypoints, hold"),
    ({"time_scaling.switch_lead": 100.0}, "time_scaling.switch_lead: must be >= 0.001 and <= "
                                          "60.0, got 100.0"),
    ({"sinusoid.phase": [0.0, 1.0]}, "sinusoid.phase: expected 1 or 7 finite values"),
    ({"waypoints.times": [-1.0, 2.0]}, "waypoints.times: must be >= 0.0"),
])
def test_a_bad_value_at_start_exits_with_2_and_one_line(node_processes, params, reason):
    proc = node_processes.start("trajectory", params={**PARAMS, **params})
    assert proc.wait(timeout=60) == 2
    log = node_processes.log(proc)
    assert reason in log and "Traceback" not in log, log


def test_the_node_declares_the_settings_table(node, probe):
    """Every parameter the node has is a setting of trajectory_settings, or the executor or
    rclpy's own: the table is the one place the docs learn the names from."""
    names = set(probe.call(ListParameters, "/trajectory/list_parameters",
                           ListParameters.Request()).result.names)
    assert names == {*trajectory_settings.BY_NAME, *trajectory_settings.OTHER_NODE_PARAMETERS}
