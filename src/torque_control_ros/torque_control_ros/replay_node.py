"""`replay`: a recorded run played to a live controller node, whose torques are compared with
the recorded commands (the ROS-level replay regression test).

    replay RUN.mcap [--ros-args -p tolerance:=1e-9 -p output:=live.mcap -p controller:=controller]
    replay --controller-params RUN.mcap > controller.yaml  # then: controller --ros-args
                                                          #   --params-file controller.yaml

The live controller must start with the recorded configuration (a parameter change at
run time would blend in, unlike the recording): `--controller-params` prints it.
Starts paused: nothing is sent until the controller is discovered (its state and trajectory
subscriptions, its command publisher and its parameter services), so nothing is lost at the
start. Then the controller's writable parameters are set to the recorded ones and the
recorded steps are played in lockstep on their own timeline (sim time on `/clock`): the
recorded JointState (unchanged CDR) of step k, and the next only once the controller has
answered it; the recorded trajectories and parameter changes go out before the step they
preceded in the recording (a parameter change waits for the controller's reply). A state
left unanswered is re-sent every 0.2 s, as the lockstep plant does. Exit 0 when every torque
matches within `tolerance`, 1 when not; `output` records what was sent and received (a file
`torque-control replay` reads like any recording).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control.errors import TorqueControlError
from trajectory_msgs.msg import JointTrajectory

from torque_control_runs import contract, offline_replay, run_info
from torque_control_runs.cli_args import load_checked, reading
from torque_control_runs.mcap_writer import McapRunWriter

from . import node_runtime

RESEND_PERIOD = 0.2        # [s] wall, like the lockstep plant
DISCOVERY_TIMEOUT = 60.0   # [s] wall
STEP_TIMEOUT = 10.0        # [s] wall without an answer: the controller is gone
_STREAM = node_runtime.PUBLISH_QOS  # both ways: the replay keeps every answer
_LATCHED = node_runtime.LATCHED_QOS


class ReplayNode(Node):
    def __init__(self, path: str):
        super().__init__("replay")
        self.executor_name = "single_threaded"
        self.tolerance = self.declare_parameter(
            "tolerance", offline_replay.DEFAULT_TOLERANCE).value
        self.output = self.declare_parameter("output", "").value
        controller = self.declare_parameter("controller", contract.CONTROLLER).value
        self.controller = "/" + controller.strip("/")
        self.recording = load_checked(path, offline_replay.load)  # one line if unreadable
        self.clock_pub = self.create_publisher(Clock, contract.CLOCK_TOPIC, _STREAM)
        self.state_pub = self.create_publisher(JointState, contract.STATE_TOPIC, _STREAM)
        self.trajectory_pub = self.create_publisher(
            JointTrajectory, contract.controller_topic(contract.JOINT_TRAJECTORY, self.controller),
            _LATCHED)
        self.commands: list[bytes] = []  # the live controller's, serialized
        self.command_sub = self.create_subscription(
            Float64MultiArray, contract.controller_topic(contract.COMMANDS, self.controller),
            self._on_command, _STREAM,
            raw=True)
        # What else the live controller says, for the `output` file (itself replayable).
        for topic, cls in ((contract.REFERENCE_TOPIC, JointState),
                           (contract.ERROR_TOPIC, Float64MultiArray),
                           (contract.EVENTS_TOPIC, ParameterEvent)):
            live = contract.controller_topic(topic.rsplit("/", 1)[1], self.controller) \
                if topic.startswith(contract.controller_topic("")) else topic
            self.create_subscription(cls, live, lambda data, topic=topic: self._on_output(
                topic, data), _STREAM, raw=True)
        self.received = {contract.REFERENCE_TOPIC: 0}
        self.sent_ns = 0  # stamp of the last state sent: the log time of the answers to it
        self.params = AsyncParameterClient(self, self.controller)
        self.writer = None

    def _on_output(self, topic: str, data: bytes) -> None:
        self.received[topic] = self.received.get(topic, 0) + 1
        self._record(topic, data, self.sent_ns)

    def _on_command(self, data: bytes) -> None:
        self.commands.append(data)
        if self.writer is not None:
            self.writer.write_cdr(contract.COMMAND_TOPIC, data, self.sent_ns)

    # --- the run ------------------------------------------------------------------------
    def spin_until(self, executor, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f"replay: no {what} within {timeout:g} s")
            executor.spin_once(timeout_sec=0.01)

    def wait_for_controller(self, executor) -> None:
        def discovered() -> bool:
            return (self.state_pub.get_subscription_count() > 0
                    and self.trajectory_pub.get_subscription_count() > 0
                    and self.command_sub.get_publisher_count() > 0
                    and self.params.services_are_ready())
        self.spin_until(executor, discovered, DISCOVERY_TIMEOUT,
                        f"controller {self.controller} discovered")

    def set_parameters(self, executor, values: dict) -> None:
        """Set `values` on the live controller at once; its read-only ones are skipped."""
        values = {k: v for k, v in values.items() if v is not None and v != []}
        names = sorted(values)
        described = self.params.describe_parameters(names)
        self.spin_until(executor, described.done, STEP_TIMEOUT, "parameter descriptions")
        writable = [d.name for d in described.result().descriptors
                    if d.name in values and not d.read_only]
        if not writable:
            return
        future = self.params.set_parameters_atomically(
            [Parameter(n, value=values[n]).to_parameter_msg() for n in writable])
        self.spin_until(executor, future.done, STEP_TIMEOUT, "set_parameters reply")
        result = future.result().result
        if not result.successful:
            raise RuntimeError(f"replay: the controller refused the recorded parameters: "
                               f"{result.reason}")

    def play(self, executor) -> np.ndarray:
        """Every recorded step in lockstep; returns the live torques (K, n)."""
        steps = self.steps = offline_replay.playable_steps(self.recording)
        self.set_parameters(executor, self.recording.parameters)
        for k, step in enumerate(steps):
            for kind, payload, data in step.events:
                if kind == "trajectory":
                    self.trajectory_pub.publish(data)
                    self._record(contract.TRAJECTORY_TOPIC, data, step.stamp_ns)
                else:
                    self.set_parameters(executor, payload)
            self._send(step)
            deadline = time.monotonic() + STEP_TIMEOUT
            resend = time.monotonic() + RESEND_PERIOD
            while len(self.commands) <= k:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"replay: step {k}: no command within "
                                       f"{STEP_TIMEOUT:g} s")
                if time.monotonic() > resend:  # re-sent, not recorded twice
                    self._send(step, record=False)
                    resend = time.monotonic() + RESEND_PERIOD
                executor.spin_once(timeout_sec=0.005)
            if (k + 1) % 1000 == 0:
                print(f"replay: {k + 1}/{len(steps)} steps", file=sys.stderr, flush=True)
        # The controller publishes the last reference after the last command.
        self.spin_until(executor, lambda: self.received[contract.REFERENCE_TOPIC]
                        >= len(steps) or not self.writer, STEP_TIMEOUT, "last reference")
        return np.array([_decode_command(c) for c in self.commands[:len(steps)]])

    def _send(self, step, record: bool = True) -> None:
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = contract.split_ns(step.stamp_ns)
        self.clock_pub.publish(clock)
        data = step.state_data
        if data is None:  # lost by the recorder, rebuilt from the tracking error
            msg = JointState(name=list(self.recording.model.joint_names), position=step.q,
                             velocity=step.v)
            msg.header.stamp = clock.clock
            data = serialize_message(msg)
        self.sent_ns = step.stamp_ns
        self.state_pub.publish(data)
        if record:
            self._record(contract.STATE_TOPIC, data, step.stamp_ns)

    def _record(self, topic: str, data: bytes, stamp_ns: int) -> None:
        if self.writer is not None:
            self.writer.write_cdr(topic, data, stamp_ns)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()

    def open_output(self) -> None:
        if not self.output:
            return
        self.writer = McapRunWriter(self.output)
        run = self.recording
        self.writer.add_metadata(run_info.VERSIONS, run_info.versions())
        self.writer.add_metadata(run_info.RUN, {"recorded_by": "replay node",
                                                "replayed_file": run.path})
        self.writer.add_metadata(run_info.PARAMETERS + self.controller.lstrip("/"),
                                 run_info.parameters_record(run.parameters, 0))
        self.writer.add_metadata(run_info.ROBOT_DESCRIPTION, run_info.robot_record(
            "replayed " + run.path, run.model.urdf_xml))
        for topic, msg_type in ((contract.STATE_TOPIC, "sensor_msgs/msg/JointState"),
                                (contract.TRAJECTORY_TOPIC,
                                 "trajectory_msgs/msg/JointTrajectory"),
                                (contract.COMMAND_TOPIC, "std_msgs/msg/Float64MultiArray"),
                                (contract.REFERENCE_TOPIC, "sensor_msgs/msg/JointState"),
                                (contract.ERROR_TOPIC, "std_msgs/msg/Float64MultiArray"),
                                (contract.EVENTS_TOPIC,
                                 "rcl_interfaces/msg/ParameterEvent")):
            self.writer.add_topic(topic, msg_type)


def _decode_command(data: bytes) -> np.ndarray:
    return np.asarray(deserialize_message(data, Float64MultiArray).data, dtype=float)


def main(args=None) -> int:
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    if len(argv) == 2 and argv[0] == "--controller-params":
        try:
            recording = load_checked(argv[1], offline_replay.load)
        except TorqueControlError as exc:
            print(f"[ERROR] {exc}", file=sys.stderr)
            return 2
        print(run_info.ros_parameters_file(recording.parameters, "controller"), end="")
        return 0
    if len(argv) != 1:
        print("usage: replay RUN.mcap [--ros-args -p tolerance:=1e-9 -p output:=live.mcap "
              "-p controller:=controller]\n       replay --controller-params RUN.mcap",
              file=sys.stderr)
        return 2

    def work(node, executor) -> int:
        try:  # the steps stream from the file: what it cannot parse is one line, exit 2
            with reading(argv[0]):
                steps = len(node.recording.steps)
        except TorqueControlError as exc:
            print(f"[ERROR] {exc}", file=sys.stderr)
            return 2
        print(f"replay: {argv[0]}: {steps} steps; waiting for {node.controller}", flush=True)
        try:
            node.wait_for_controller(executor)
            node.open_output()
            tau = node.play(executor)
        except (TimeoutError, RuntimeError) as exc:
            print(exc, file=sys.stderr)
            return 3
        rec = node.recording
        compared = [k for k, s in enumerate(node.steps) if s.tau is not None]
        recorded = np.array([node.steps[k].tau for k in compared]).reshape(-1, rec.model.n)
        tau = tau[compared].reshape(-1, rec.model.n)
        deviation = np.max(np.abs(tau - recorded), axis=0, initial=0.0)
        print("max |live - recorded| torque per joint [N m]")
        print(offline_replay.table(rec.model.joint_names, {"max deviation": deviation}))
        ok, line = offline_replay.ReplayResult.of_arrays(
            rec.model.joint_names, np.array([node.steps[k].stamp_ns for k in compared]) * 1e-9,
            tau, recorded, node.tolerance).verdict(node.tolerance)
        print(line, flush=True)
        return 0 if ok else 1

    return node_runtime.run(lambda: ReplayNode(argv[0]), args, work)
