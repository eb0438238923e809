"""The realtime plant's wait for a late answer (`stale_command` wait) is bounded by
`max_wait`, with the probe as a controller that keeps answering an old state. (Its own
module: the watchdog tests keep a plant running on the same topics.)"""

import numpy as np
from ros_testing import EVERY_MESSAGE, STARTUP_TIMEOUT, stamp_ns
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_plant_watchdog import DAMPING, MODEL, Q0, TIMEOUT, consecutive_pairs, hold_torque, \
    send_for
from torque_control_ros.conversions import float_array
from torque_control_runs import array_layouts, contract


def test_a_wait_that_runs_out_holds_until_a_fresh_command(node_processes, probe):
    """A controller that keeps answering an old state does not stop sim time for good: after
    max_wait the steps hold (and do not wait again) until a fresh command is applied."""
    max_wait = 0.3
    proc = node_processes.start("plant", params={
        "mode": "realtime", "initial_positions": Q0.tolist(), "command_timeout": TIMEOUT,
        "hold_damping": DAMPING, "hold_stiffness": 0.0, "max_wait": max_wait})
    states = probe.collect(JointState, "/joint_states", EVERY_MESSAGE)
    commands = probe.node.create_publisher(Float64MultiArray, "/controller/commands",
                                           EVERY_MESSAGE)
    probe.wait_for(lambda: len(states) > 100 and commands.get_subscription_count() > 0,
                   STARTUP_TIMEOUT, "the plant's joint states and subscription")
    tau = MODEL.gravity(Q0)
    stale = float_array(tau, array_layouts.command_blocks(MODEL.joint_names)
                        + ((contract.command_label(stamp_ns(states[0])), 1),))
    log = lambda: node_processes.log(proc)  # noqa: E731
    send_for(probe, commands, stale, 0.2)
    probe.wait_for(lambda: "waiting for the controller" in log(), 5.0, "the wait")
    waited_at = len(states)
    send_for(probe, commands, stale, 1.5)  # past max_wait, commands still coming
    assert f"no answer within max_wait {max_wait:g} s: holding the arm" in log()
    assert len(states) > waited_at + 500  # the steps went on (holding) after the wait
    last = list(states[-50:])
    assert max(np.max(np.abs(np.array(b.effort) - hold_torque(a)))
               for a, b in consecutive_pairs(last)) < 1e-9
    assert log().count("waiting for the controller") == 1  # no new wait while holding
    start = len(states)
    send_for(probe, commands, tau, 0.3)  # a fresh (unnamed) command: applied again
    assert sum(np.array_equal(m.effort, tau) for m in states[start:]) > 50
    assert node_processes.stop(proc) == 0, log()
