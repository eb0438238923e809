"""The controller as a managed lifecycle node (`autostart: false`), driven by an rclpy client of
/controller/change_state and /controller/get_state, with the probe as the plant: nothing is
subscribed or commanded until configure; a failing configure (unknown robot, gains of the
wrong length) is FAILURE with the reason on one log line and stays unconfigured; configure ->
activate -> every state answered; deactivate -> no command, /diagnostics says inactive;
activate again -> commands resume (after a 2 s stamp jump during the pause) exactly as a
core controller that restarts its clock answers; cleanup -> configure again with other
topics, joint order and law, which the outputs follow."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from ros_testing import EVERY_MESSAGE, LATCHED, STARTUP_TIMEOUT, StandInPlant, stamp_ns
from std_msgs.msg import Float64MultiArray
from torque_control.controller import Controller
from torque_control.model import RobotModel
from torque_control.trajectories import hold
from torque_control_ros.conversions import joint_state, read_trajectory, trajectory_msg
from trajectory_msgs.msg import JointTrajectory

LAW = "passivity_adaptive"
MODEL = RobotModel.from_urdf("iiwa")
NAMES = list(MODEL.joint_names)
Q_HOLD = 0.3 * (MODEL.limits.upper + MODEL.limits.lower) + 0.1
RNG = np.random.default_rng(11)
NS = 1_000_000_000
QUIET = 0.5  # [s] wall: how long "no answer" is watched for


class Plant(StandInPlant):
    """The stand-in plant on `state_topic`, listening on `command_topic`."""

    def __init__(self, probe, state_topic="/joint_states", command_topic="/controller/commands"):
        super().__init__(probe, state_topic, command_topic)
        self.sent = {}  # stamp -> (q, v)

    def send(self, q=None, v=None, jump: int = 1_000_000) -> int:
        if q is None:
            q, v = Q_HOLD + RNG.uniform(-0.2, 0.2, 7), RNG.uniform(-0.5, 0.5, 7)
        stamp = self.publish(joint_state(NAMES, 0, q, v, np.zeros(7)), self.stamp + jump)
        self.stamp = stamp
        self.sent[stamp] = (np.array(q, dtype=float), np.array(v, dtype=float))
        return stamp

    def step(self, timeout: float = 10.0) -> int:
        stamp = self.send()
        self.probe.wait_for(lambda: self.answered(stamp), timeout, f"the answer to {stamp}")
        return stamp

    def start(self) -> None:
        """States until one is answered (the latched trajectory may come after activate)."""
        sent = []
        self.probe.wait_for(lambda: sent.append(self.send(Q_HOLD, np.zeros(7))) or any(
            self.answered(s) for s in sent[:-1]), STARTUP_TIMEOUT, "a first answer")
        self.probe.wait_for(lambda: self.answered(self.stamp), 10.0, "the last start-up state")

    def answers(self) -> list[tuple[int, np.ndarray]]:
        """(stamp, command) of every answer, in order."""
        self.probe.wait_for(lambda: len(self.commands) == len(self.references), 5.0,
                            "every command")
        return [(stamp_ns(r), np.array(c.data)) for r, c in zip(self.references, self.commands)]

    def close(self) -> None:
        self.commands.close()
        self.references.close()
        self.probe.node.destroy_publisher(self.states)


def lifecycle(probe, transition: int) -> bool:
    return probe.call(ChangeState, "/controller/change_state", ChangeState.Request(
        transition=Transition(id=transition)), timeout=30.0).success


def state_of(probe) -> str:
    return probe.call(GetState, "/controller/get_state", GetState.Request()).current_state.label


def set_parameters(probe, values: dict):
    request = SetParameters.Request(
        parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    return probe.call(SetParameters, "/controller/set_parameters", request).results


def twin_commands(law: str, trajectory, sent: dict, phases: list[list[int]]) -> dict:
    """stamp -> the core controller's torque, fed the answered states phase by phase, its
    clock restarted at each activation (as the node does)."""
    twin = Controller(MODEL, {"controller_type": law,
                              "torque_limits": MODEL.limits.effort.tolist()})
    twin.set_trajectory(trajectory, None)
    out = {}
    for stamps in phases:
        twin.restart_clock()
        for stamp in stamps:
            out[stamp] = twin.compute(stamp, *sent[stamp])
    return out


@pytest.fixture(scope="module")
def node(node_processes, probe):
    proc = node_processes.start("controller", params={
        "autostart": False, "controller_type": LAW, "state_timeout": 30.0})
    probe.wait_for(lambda: "controller" in probe.node.get_node_names(), STARTUP_TIMEOUT,
                   "the controller node")
    diagnostics = probe.collect(DiagnosticArray, "/diagnostics", EVERY_MESSAGE)
    trajectories = probe.node.create_publisher(JointTrajectory,
                                               "/controller/joint_trajectory", LATCHED)
    msg = trajectory_msg(hold(Q_HOLD, 60.0), NAMES)
    trajectories.publish(msg)
    yield proc, diagnostics, read_trajectory(msg, MODEL.joint_names, MODEL.limits)[0]
    assert node_processes.stop(proc) == 0, node_processes.log(proc)


def statuses(diagnostics, since: int = 0):
    return [m.status[0] for m in diagnostics[since:]]


def test_it_starts_unconfigured_subscribing_and_commanding_nothing(node, probe):
    _, diagnostics, _ = node
    assert state_of(probe) == "unconfigured"
    probe.wait_for(lambda: any(s.message == "unconfigured" for s in statuses(diagnostics)),
                   5.0, "an unconfigured status")
    assert probe.node.count_subscribers("/joint_states") == 0
    assert probe.node.count_publishers("/controller/commands") == 0


@pytest.mark.parametrize("changes, reason", [
    ({"robot": "no_such_robot"}, "configure failed: URDF file not found: no_such_robot"),
    ({f"{LAW}.kp": [1.0, 2.0, 3.0]}, f"configure failed: {LAW}.kp: expected a scalar or 7"),
    ({"command_joints": NAMES[:6]}, "configure failed: command_joints: must name each"),
])
def test_a_failing_configure_says_why_in_one_line_and_stays_unconfigured(
        node, node_processes, probe, changes, reason):
    proc, diagnostics, _ = node
    if "robot" not in changes:  # declared by the first configure, from the robot
        # (command_joints, and the gains: designed from the robot's model)
        assert lifecycle(probe, Transition.TRANSITION_CONFIGURE)
        assert lifecycle(probe, Transition.TRANSITION_CLEANUP)
    old = get_values(probe, list(changes))
    assert all(r.successful for r in set_parameters(probe, changes))  # unconfigured: taken
    n = len(diagnostics)
    assert not lifecycle(probe, Transition.TRANSITION_CONFIGURE)
    assert state_of(probe) == "unconfigured"
    lines = [line for line in node_processes.log(proc).splitlines() if "configure failed" in line]
    assert reason in lines[-1], lines[-1]
    probe.wait_for(lambda: any(s.level == DiagnosticStatus.ERROR and reason in s.message
                               for s in statuses(diagnostics, n)), 5.0, "the ERROR status")
    assert probe.node.count_subscribers("/joint_states") == 0
    assert all(r.successful for r in set_parameters(probe, old))


def get_values(probe, names):
    answer = probe.call(GetParameters, "/controller/get_parameters",
                        GetParameters.Request(names=names))
    return {n: parameter_value_to_python(v) for n, v in zip(names, answer.values)}


def test_configure_activate_deactivate_activate_cleanup_configure(node, probe):
    _, diagnostics, trajectory = node
    plant = Plant(probe)
    assert lifecycle(probe, Transition.TRANSITION_CONFIGURE)
    assert state_of(probe) == "inactive"
    probe.wait_for(lambda: plant.states.get_subscription_count() > 0, 10.0, "its subscription")
    quiet = [plant.send() for _ in range(10)]  # configured, inactive: no answer
    time.sleep(QUIET)
    assert not plant.references and not plant.commands
    probe.wait_for(lambda: any(s.message.startswith("inactive") for s in statuses(diagnostics)),
                   5.0, "an inactive status")

    assert lifecycle(probe, Transition.TRANSITION_ACTIVATE)
    assert state_of(probe) == "active"
    plant.start()
    first = [plant.step() for _ in range(30)]
    (refused,) = set_parameters(probe, {"robot": "panda"})
    assert not refused.successful and "read-only while configured" in refused.reason

    assert lifecycle(probe, Transition.TRANSITION_DEACTIVATE)
    assert state_of(probe) == "inactive"
    n_answers, n_status = len(plant.references), len(diagnostics)
    paused = [plant.send() for _ in range(10)] + [plant.send(jump=2 * NS)]
    paused += [plant.send() for _ in range(10)]
    time.sleep(QUIET)
    assert len(plant.references) == n_answers and len(plant.commands) == n_answers
    probe.wait_for(lambda: any(s.level == DiagnosticStatus.WARN and "inactive" in s.message
                               for s in statuses(diagnostics, n_status)), 5.0,
                   "/diagnostics saying inactive")

    assert lifecycle(probe, Transition.TRANSITION_ACTIVATE)
    again = [plant.step() for _ in range(30)]
    answers = plant.answers()
    answered = [s for s, _ in answers]
    assert not set(quiet + paused) & set(answered)
    phase_1 = answered[:answered.index(again[0])]
    assert phase_1[-30:] == first and answered[len(phase_1):] == again
    expected = twin_commands(LAW, trajectory, plant.sent, [phase_1, again])
    deviation = max(float(np.max(np.abs(tau - expected[s]))) for s, tau in answers)
    assert deviation == 0.0

    assert lifecycle(probe, Transition.TRANSITION_DEACTIVATE)
    assert lifecycle(probe, Transition.TRANSITION_CLEANUP)
    assert state_of(probe) == "unconfigured"
    probe.wait_for(lambda: probe.node.count_publishers("/controller/commands") == 0, 10.0,
                   "the command publisher gone")
    plant.close()
    print(f"\nlifecycle: {len(phase_1)} + {len(again)} states answered, {len(quiet)} "
          f"inactive before and {len(paused)} during the pause unanswered, "
          f"max |tau - twin| {deviation:g} N m")

    # Configure again with other parameters: topics, joint order, law.
    order = NAMES[::-1]
    other = {"state_topic": "/robot/joint_states", "command_topic": "/effort/commands",
             "command_joints": order, "controller_type": "pd_gravity"}
    assert all(r.successful for r in set_parameters(probe, other))
    plant = Plant(probe, "/robot/joint_states", "/effort/commands")
    old_topic = probe.collect(Float64MultiArray, "/controller/commands", EVERY_MESSAGE)
    assert lifecycle(probe, Transition.TRANSITION_CONFIGURE)
    assert lifecycle(probe, Transition.TRANSITION_ACTIVATE)
    plant.start()
    steps = [plant.step() for _ in range(20)]
    answers = plant.answers()
    expected = twin_commands("pd_gravity", trajectory, plant.sent, [[s for s, _ in answers]])
    index = [NAMES.index(j) for j in order]
    assert all(np.array_equal(tau, expected[s][index]) for s, tau in answers)
    assert [s for s, _ in answers][-20:] == steps and not old_topic
    plant.close()
    old_topic.close()


@pytest.mark.parametrize("params, reason", [
    ({"robot": "no_such_robot"}, "URDF file not found: no_such_robot"),
    ({"command_topic": "bad topic"}, "command_topic: invalid topic name 'bad topic'"),
    ({"command_joints": NAMES[::-1][:6]}, "command_joints: must name each controlled joint"),
])
def test_with_autostart_a_failing_configure_exits_with_2_and_one_line(node_processes, params,
                                                                      reason):
    proc = node_processes.start("controller", "controller", params)
    assert proc.wait(timeout=60) == 2
    log = node_processes.log(proc)
    assert reason in log and "Traceback" not in log and len(log.splitlines()) == 1, log
