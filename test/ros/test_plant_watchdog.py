"""The realtime plant's command watchdog, with the probe as the controller: without a fresh
command it holds the arm with gravity compensation + damping (and warns once per outage);
fresh commands are applied; malformed ones are dropped and never applied."""

import time

import numpy as np
import pytest
from ros_testing import EVERY_MESSAGE, STARTUP_TIMEOUT, stamp_ns
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control.model import RobotModel
from torque_control_ros.conversions import float_array
from torque_control_runs import array_layouts, contract

MODEL = RobotModel.from_urdf("iiwa")
Q0 = np.array([0.3, 0.5, -0.2, -1.0, 0.1, 0.4, 0.0])
DAMPING = 20.0  # [1/s]
TIMEOUT = 0.2  # [s] longer than a loaded machine's gaps between the probe's commands
HOLD_WARNING = f"no command for {TIMEOUT} s: holding the arm"


@pytest.fixture(scope="module")
def plant(node_processes, probe):
    proc = node_processes.start("plant", params={
        "mode": "realtime", "initial_positions": Q0.tolist(), "command_timeout": TIMEOUT,
        "hold_damping": DAMPING, "hold_stiffness": 0.0,  # the damping-only hold, exactly
        "max_wait": 3.0})  # longer than the wait test's stale commands
    states = probe.collect(JointState, "/joint_states", EVERY_MESSAGE)
    probe.wait_for(lambda: len(states) > 300, STARTUP_TIMEOUT, "the plant's joint states")
    proc.states = states
    yield proc
    assert node_processes.stop(proc) == 0, node_processes.log(proc)
    assert "Traceback" not in node_processes.log(proc)


def consecutive_pairs(states):
    """(previous, next) states one step apart: the effort of `next` answers `previous`."""
    for a, b in zip(states, states[1:]):
        if stamp_ns(b) - stamp_ns(a) == 1_000_000:
            yield a, b


def hold_torque(msg) -> np.ndarray:
    q = np.array(msg.position)
    return MODEL.gravity(q) - DAMPING * MODEL.mass_matrix(q) @ np.array(msg.velocity)


def test_without_commands_the_plant_holds_the_arm(plant, node_processes):
    window = list(plant.states[-300:])
    deviation = max(np.max(np.abs(np.array(b.effort) - hold_torque(a)))
                    for a, b in consecutive_pairs(window))
    assert deviation < 1e-9
    q = np.array(window[-1].position)
    assert np.max(np.abs(q - Q0)) < 1e-3  # exact gravity model: the arm stays put
    assert node_processes.log(plant).count(HOLD_WARNING) == 1


def send_for(probe, publisher, tau, seconds: float) -> None:
    """Publish tau (or a ready message) every 2 ms for `seconds`."""
    msg = tau if isinstance(tau, Float64MultiArray) else Float64MultiArray(data=tau)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        publisher.publish(msg)
        time.sleep(0.002)


def test_fresh_commands_are_applied_and_bad_ones_dropped(plant, node_processes, probe):
    commands = probe.node.create_publisher(Float64MultiArray, "/controller/commands",
                                           EVERY_MESSAGE)
    probe.wait_for(lambda: commands.get_subscription_count() > 0, STARTUP_TIMEOUT,
                   "the plant's subscription")
    tau = MODEL.gravity(Q0) + np.linspace(-0.5, 0.5, 7)
    start = len(plant.states)

    def applied() -> int:  # states the probe has received with tau applied
        return sum(np.array_equal(m.effort, tau) for m in plant.states[start:])

    # sent until seen: the probe's inbox and the plant's log lag on a loaded machine
    probe.wait_for(lambda: send_for(probe, commands, tau, 0.1) or applied() > 100,
                   STARTUP_TIMEOUT, "100 states with the command applied")
    probe.wait_for(lambda: "commands are back" in node_processes.log(plant), 5.0,
                   "'commands are back'")

    for bad, reason in (([1.0, 2.0], "command has 2 values, expected 7"),
                        (np.where(np.arange(7) == 2, np.nan, tau),
                         "command has a non-finite value")):
        # the plant warns about dropped commands at most once a second: sent until it does
        probe.wait_for(lambda: send_for(probe, commands, bad, 0.1) or
                       f"command dropped: {reason}" in node_processes.log(plant),
                       STARTUP_TIMEOUT, f"the warning '{reason}'")
    assert all(np.all(np.isfinite(m.effort)) for m in plant.states[start:])
    probe.wait_for(lambda: node_processes.log(plant).count(HOLD_WARNING) >= 2, 5.0,
                   "the next outage's warning")
    held_from = len(plant.states)  # and 0.2 s on, the probe has the hold's states too
    probe.wait_for(lambda: len(plant.states) > held_from + 200, 5.0, "states of the hold")
    last = list(plant.states[-50:])
    assert max(np.max(np.abs(np.array(b.effort) - hold_torque(a)))
               for a, b in consecutive_pairs(last)) < 1e-9


def test_a_command_for_an_old_state_makes_the_plant_wait_for_the_answer(plant, node_processes,
                                                                       probe):
    """`stale_command` wait (the default): sim time stops while the latest command answers a
    state more than command_max_age old, and goes on with the next fresh one."""
    commands = probe.node.create_publisher(Float64MultiArray, "/controller/commands",
                                           EVERY_MESSAGE)
    probe.wait_for(lambda: commands.get_subscription_count() > 0, STARTUP_TIMEOUT,
                   "the plant's subscription")
    tau = MODEL.gravity(Q0)
    old = stamp_ns(plant.states[0])  # far more than command_max_age (5 ms) ago
    stale = float_array(tau, array_layouts.command_blocks(MODEL.joint_names)
                        + ((contract.command_label(old), 1),))

    def newest_after(seconds: float) -> int:
        end = time.monotonic() + seconds
        while time.monotonic() < end:  # faster than command_timeout: no watchdog hold
            commands.publish(stale)
            time.sleep(0.002)
        return max(stamp_ns(m) for m in plant.states)

    stopped = newest_after(1.0)  # the states stepped before the wait have all come by then
    assert newest_after(0.5) == stopped  # no step in the next half second (max_wait 3 s)
    assert "waiting for the controller" in node_processes.log(plant)
    start = len(plant.states)
    send_for(probe, commands, tau, 0.3)  # unnamed commands are fresh: the steps go on
    probe.wait_for(lambda: len(plant.states) > start + 100, 5.0, "steps after the wait")
    assert stamp_ns(plant.states[-1]) > stopped


def test_an_unknown_stale_command_policy_is_refused_by_name(node_processes):
    proc = node_processes.start("plant", params={"mode": "realtime", "stale_command": "later"})
    assert proc.wait(timeout=STARTUP_TIMEOUT) == 2, node_processes.log(proc)
    assert "stale_command: unknown 'later'; valid names: wait, hold" in \
        node_processes.log(proc)
