"""ros2_control interop by configuration alone: the controller started with
config/ros2_control_example.yaml, the probe playing both ros2_control roles with their exact
topics, types and QoS: joint_state_broadcaster (sensor_msgs/JointState on /joint_states, the arm's
joints among uncontrolled ones, every joint with position, velocity and effort, NaN where an
interface is missing, in a new order every message) and an
effort_controllers/JointGroupEffortController (std_msgs/Float64MultiArray on
/effort_controller/commands, one effort per joint in ITS `joints` order). Every command is the
core Controller's torque for that state, in the effort controller's order."""

import os

import numpy as np
import pytest
import yaml
from lifecycle_msgs.srv import GetState
from rclpy.qos import qos_profile_system_default
from ros_testing import LATCHED, STARTUP_TIMEOUT, StandInPlant, stamp_ns
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control.controller import Controller
from torque_control.model import RobotModel
from torque_control.trajectories import hold
from torque_control_ros.conversions import read_trajectory, trajectory_msg
from trajectory_msgs.msg import JointTrajectory

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "config", "ros2_control_example.yaml")
PARAMS = yaml.safe_load(open(CONFIG))["controller"]["ros__parameters"]
MODEL = RobotModel.from_urdf(PARAMS["robot"])
NAMES = list(MODEL.joint_names)
EXTRA = ["gripper_finger_left", "gripper_finger_right", "linear_axis"]  # not controlled
Q_HOLD = 0.3 * (MODEL.limits.upper + MODEL.limits.lower) + 0.1
RNG = np.random.default_rng(12)
NS = 1_000_000_000


class Ros2Control(StandInPlant):
    """joint_state_broadcaster and the JointGroupEffortController, as the probe plays them."""

    def __init__(self, probe):
        # Both ros2_control controllers use rclcpp::SystemDefaultsQoS(); the probe keeps
        # every command besides, to compare each one.
        super().__init__(probe, command_topic=PARAMS["command_topic"],
                         state_qos=qos_profile_system_default)
        self.effort_controller = probe.collect(Float64MultiArray, PARAMS["command_topic"],
                                               qos_profile_system_default)
        self.sent = {}  # stamp -> (q, v) of the controlled joints, model order

    def broadcast(self, q, v) -> int:
        """A joint_state_broadcaster message: every joint, shuffled; the extra ones with
        NaN velocity and effort (position-only interfaces)."""
        names = NAMES + EXTRA
        position = np.concatenate([q, RNG.uniform(-1.0, 1.0, len(EXTRA))])
        velocity = np.concatenate([v, np.full(len(EXTRA), np.nan)])
        effort = np.concatenate([RNG.uniform(-50.0, 50.0, len(NAMES)),
                                 np.full(len(EXTRA), np.nan)])
        order = RNG.permutation(len(names))
        msg = JointState(name=[names[i] for i in order], position=position[order].tolist(),
                         velocity=velocity[order].tolist(), effort=effort[order].tolist())
        stamp = self.publish(msg)
        self.sent[stamp] = (np.array(q, dtype=float), np.array(v, dtype=float))
        return stamp

    def step(self) -> int:
        stamp = self.broadcast(Q_HOLD + RNG.uniform(-0.2, 0.2, 7), RNG.uniform(-0.5, 0.5, 7))
        self.probe.wait_for(lambda: self.answered(stamp), 10.0, f"the answer to {stamp}")
        return stamp


@pytest.fixture(scope="module")
def robot(node_processes, probe):
    proc = node_processes.start("controller", None, None, "--ros-args", "--params-file", CONFIG)
    fake = Ros2Control(probe)
    trajectories = probe.node.create_publisher(JointTrajectory,
                                               "/controller/joint_trajectory", LATCHED)
    probe.wait_for(lambda: fake.states.get_subscription_count() > 0, STARTUP_TIMEOUT,
                   "the controller's subscription")
    msg = trajectory_msg(hold(Q_HOLD, 60.0), NAMES)
    fake.trajectory = read_trajectory(msg, MODEL.joint_names, MODEL.limits)[0]
    trajectories.publish(msg)
    sent = []  # until the controller has the trajectory
    probe.wait_for(lambda: sent.append(fake.broadcast(Q_HOLD, np.zeros(7))) or any(
        fake.answered(s) for s in sent[:-1]), STARTUP_TIMEOUT, "a first answer")
    probe.wait_for(lambda: fake.answered(fake.stamp), 10.0, "the last start-up state")
    yield fake
    assert node_processes.stop(proc) == 0, node_processes.log(proc)


def test_the_example_commands_the_effort_controller_in_its_joint_order(robot, probe):
    assert PARAMS["command_joints"] != NAMES, "the example should show a reordering"
    assert probe.call(GetState, "/controller/get_state",
                      GetState.Request()).current_state.label == "active"  # autostart
    steps = [robot.step() for _ in range(50)]
    probe.wait_for(lambda: len(robot.commands) == len(robot.references), 5.0, "every command")
    answers = [(stamp_ns(r), np.array(c.data)) for r, c in zip(robot.references, robot.commands)]
    assert [s for s, _ in answers][-50:] == steps
    twin = Controller(MODEL, {**PARAMS, "torque_limits": MODEL.limits.effort.tolist()})
    twin.set_trajectory(robot.trajectory, None)
    index = [NAMES.index(j) for j in PARAMS["command_joints"]]
    deviation = 0.0
    for stamp, command in answers:
        assert command.shape == (len(PARAMS["command_joints"]),)
        expected = twin.compute(stamp, *robot.sent[stamp])[index]
        deviation = max(deviation, float(np.max(np.abs(command - expected))))
    assert deviation == 0.0
    probe.wait_for(lambda: robot.effort_controller and np.array_equal(
        robot.effort_controller[-1].data, answers[-1][1]), 5.0,
        "the last command at a SystemDefaultsQoS subscriber")
    assert probe.node.count_publishers("/controller/commands") == 0
    print(f"\nros2_control: {len(answers)} JointStates with {len(EXTRA)} extra joints in "
          f"shuffled order answered on {PARAMS['command_topic']} in its joint order, "
          f"max |tau - core| {deviation:g} N m")
