"""Helpers of the ROS tests: QoS of the probe's subscriptions, stamps, the three-node loop."""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control.model import RobotModel
from torque_control_ros.conversions import read_trajectory
from torque_control_runs import contract
from torque_control_sim.scenarios import build_scenario
from trajectory_msgs.msg import JointTrajectory

# Deep enough that the probe keeps every message of a lockstep run.
EVERY_MESSAGE = QoSProfile(depth=100000, reliability=QoSReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
DT_NS = 1_000_000  # the plant's default 1 ms step
STARTUP_TIMEOUT = 60.0  # [s] a node process on a loaded 2-core machine


def stamp_ns(msg) -> int:
    return contract.stamp_ns(msg.header.stamp)


def status_fields(status) -> dict:
    """A DiagnosticStatus's key -> value."""
    return {kv.key: kv.value for kv in status.values}


class StandInPlant:
    """The probe in the plant's place: publishes JointStates stamped on its own 1 ms clock,
    collects the controller's commands and references (an answer is found by the stamp of
    the state it answers)."""

    def __init__(self, probe, state_topic: str = contract.STATE_TOPIC,
                 command_topic: str = contract.COMMAND_TOPIC, state_qos=EVERY_MESSAGE):
        self.probe = probe
        self.states = probe.node.create_publisher(JointState, state_topic, state_qos)
        self.commands = probe.collect(Float64MultiArray, command_topic, EVERY_MESSAGE)
        self.references = probe.collect(JointState, contract.REFERENCE_TOPIC, EVERY_MESSAGE)
        self.stamp = 0  # the stand-in's clock [ns]

    def publish(self, msg: JointState, stamp: int | None = None) -> int:
        """`msg` stamped at the next 1 ms of the clock, or at `stamp` (the clock stays)."""
        if stamp is None:
            self.stamp += DT_NS
            stamp = self.stamp
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        self.states.publish(msg)
        return stamp

    def answered(self, stamp: int) -> bool:
        return any(stamp_ns(ref) == stamp for ref in self.references)


class HeldStandInPlant(StandInPlant):
    """The stand-in plant of a controller that holds a posture: with the trajectory topic
    (latched) and /diagnostics; `start` starts the controller against it."""

    def __init__(self, probe):
        super().__init__(probe)
        self.trajectories = probe.node.create_publisher(
            JointTrajectory, "/controller/joint_trajectory", LATCHED)
        self.diagnostics = probe.collect(DiagnosticArray, "/diagnostics", EVERY_MESSAGE)
        self.controller = None

    def start(self, node_processes, params: dict, trajectory: JointTrajectory, send_state):
        """The controller process with `params`, the trajectory sent, then `send_state()`
        (which returns the stamp it sent) re-sent, as the lockstep plant does, until the
        controller answers one: it has the trajectory."""
        self.controller = node_processes.start("controller", params=params)
        self.probe.wait_for(lambda: self.states.get_subscription_count() > 0, STARTUP_TIMEOUT,
                            "the controller's subscription")
        self.trajectories.publish(trajectory)
        sent = []
        self.probe.wait_for(lambda: sent.append(send_state()) or any(
            self.answered(s) for s in sent[:-1]), STARTUP_TIMEOUT, "a first answer")
        return self.controller


@dataclass
class Loop:
    plant: object
    trajectory_node: object
    controller: object
    trajectory: object      # the SampledTrajectory as the controller reads the message
    commands: list          # every ~/commands, in order
    references: list        # every ~/reference
    states: list            # every /joint_states

    def processes(self):
        return (self.plant, self.trajectory_node, self.controller)

    def close(self) -> None:
        for inbox in (self.commands, self.references, self.states):
            inbox.close()

    def sim_time(self) -> float:
        return stamp_ns(self.states[-1]) * 1e-9 if self.states else 0.0


def start_loop(node_processes, probe, controller: dict, plant: dict | None = None,
               trajectory: dict | None = None) -> Loop:
    """Trajectory and controller nodes, then the lockstep plant started at the received
    trajectory's first point (as the harness resets its plant). A `scenario` in `controller`
    is the plant's; the controller gets its torque limits and stated uncertainty (it knows
    no scenarios)."""
    controller = dict(controller)
    scenario = controller.pop("scenario", "nominal")
    built = build_scenario(scenario, controller.get("robot", "iiwa"))
    controller.setdefault("torque_limits", built.torque_limits.tolist())
    for field in ("payload_mass", "payload_com", "inertia_scale", "viscous",
                  "coulomb"):  # what it is told
        controller.setdefault(f"uncertainty.{field}",
                              [float(x) for x in getattr(built.uncertainty, field)])
    commands = probe.collect(Float64MultiArray, "/controller/commands", EVERY_MESSAGE)
    references = probe.collect(JointState, "/controller/reference", EVERY_MESSAGE)
    states = probe.collect(JointState, "/joint_states", EVERY_MESSAGE)
    sent = probe.collect(JointTrajectory, "/controller/joint_trajectory", LATCHED)
    trajectory_node = node_processes.start("trajectory", params=trajectory or {"robot": "iiwa"})
    controller_node = node_processes.start("controller", params=controller)
    probe.wait_for(lambda: sent, STARTUP_TIMEOUT, "the trajectory node's message")
    model = RobotModel.from_urdf(controller.get("robot", "iiwa"))
    sampled, _ = read_trajectory(sent[0], model.joint_names, model.limits)
    q0, v0, _ = sampled.sample(0.0)
    plant_params = {"mode": "lockstep", "scenario": scenario,
                    "wait_for_subscribers": 2,  # the controller and the probe see step 0
                    "initial_positions": q0.tolist(), "initial_velocities": v0.tolist(),
                    **(plant or {})}
    # The run starts the moment the controller is active and has the trajectory: the probe
    # takes its outputs from the first step only once it has matched its publishers
    probe.wait_for(lambda: all(inbox.subscription.get_publisher_count() > 0
                               for inbox in (commands, references)), STARTUP_TIMEOUT,
                   "the probe matched with the controller's commands and references")
    plant_node = node_processes.start("plant", params=plant_params)
    sent.close()
    return Loop(plant_node, trajectory_node, controller_node, sampled, commands, references,
                states)
