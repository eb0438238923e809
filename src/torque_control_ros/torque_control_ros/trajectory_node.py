"""`trajectory`: sends the configured motion once, as a joint_trajectory_controller client.

`trajectory_msgs/JointTrajectory` (positions, velocities, accelerations, time_from_start;
header stamp 0 = "start at the controller's next state") on `topic`, reliable and transient
local so that a controller started later still receives it. Motions (`motion`):
- `sinusoid`: q_d = center + amplitude sin(2 pi frequency t + phase); the defaults are the
  project's standard sinusoid (`trajectories.standard_sinusoid`);
- `waypoints`: `waypoints.positions` (N x n, row-major) reached at `waypoints.times`, at rest
  at each, quintic in between (default: stay at the neutral posture);
- `hold`: stay at `hold.positions` for `duration`.
The motion is checked against the joint limits, then sampled every `sample_dt` with its
analytic q, v, a (`to_points`); with `time_scaling: limits` it is retimed along its path
(`torque_control.time_scaling.retime`, TOPP-RA) so that the model's torque stays within
`time_scaling.torque_margin` x `torque_limits`, and the stretch is logged. Setting either at
runtime sends the motion again, retimed or not (a new trajectory: the controller follows it
from its next state, from the path's start); a value the motion cannot be retimed with is
refused with the reason. With `wait_for_recorder` it is sent once the recorder is matched on
the topic (the start handshake: a live sample, not a late joiner's history, which a busy
recorder was seen to miss).
"""

from __future__ import annotations

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from torque_control.value_rules import joint_vector
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.time_scaling import DEFAULT_TORQUE_MARGIN, TIME_SCALINGS, retime
from torque_control.trajectories import Sinusoid, hold, point_to_point, standard_sinusoid
from torque_control_runs import contract
from trajectory_msgs.msg import JointTrajectory

from . import node_runtime
from .conversions import trajectory_msg
from .params import declare, declare_robot, describe

MOTIONS = ("sinusoid", "waypoints", "hold")
SCALING = ("time_scaling", "time_scaling.torque_margin")  # the live parameters


def build_motion(model: RobotModel, p: dict):
    """The configured motion (see module docstring) from parameter values."""
    n = model.n
    if p["motion"] == "sinusoid":
        return Sinusoid(*(joint_vector(f"sinusoid.{k}", p[f"sinusoid.{k}"], n)
                          for k in ("center", "amplitude", "frequency", "phase")),
                        p["duration"])
    if p["motion"] == "waypoints":
        times = np.asarray(p["waypoints.times"], dtype=float)
        positions = np.asarray(p["waypoints.positions"], dtype=float)
        if positions.size != times.size * n:
            raise TorqueControlError(f"waypoints.positions: expected {times.size} x {n} "
                                     f"values (one row per time), got {positions.size}")
        return point_to_point(times, positions.reshape(times.size, n))
    if p["motion"] == "hold":
        return hold(joint_vector("hold.positions", p["hold.positions"], n), p["duration"])
    raise TorqueControlError(f"motion: unknown {p['motion']!r}; use one of {MOTIONS}")


class TrajectoryNode(Node):
    def __init__(self):
        super().__init__("trajectory")
        self.executor_name = node_runtime.declare_executor(self)
        model = declare_robot(self)
        p = self._declare(model)
        self.model, self.p = model, p
        self.motion = build_motion(model, p)
        self.motion.check_limits(model.limits, joint_names=model.joint_names)
        self.torque_limits = joint_vector("torque_limits", p["torque_limits"], model.n)
        self.scaling = tuple(p[name] for name in SCALING)
        self.trajectory, self.stretch_line = self.prepare(*self.scaling)
        self.publisher = self.create_publisher(JointTrajectory, p["topic"],
                                               node_runtime.LATCHED_QOS)
        self.sent_once, self._pending = False, None
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        if p["wait_for_recorder"]:
            self.handshake = self.create_timer(0.05, self.send_once_recorded)
        else:
            self.send()

    def prepare(self, scaling: str, margin: float):
        """(the trajectory to send, the stretch's log line or None) for a time scaling."""
        if scaling not in TIME_SCALINGS:
            raise TorqueControlError(f"time_scaling: unknown {scaling!r}; valid names: "
                                     f"{', '.join(TIME_SCALINGS)}")
        if scaling == "none":
            return self.motion.to_points(self.p["sample_dt"]), None
        retimed = retime(self.motion, self.model, self.torque_limits, margin,
                         dt=self.p["sample_dt"])
        return retimed.trajectory, retimed.summary()

    def send(self) -> None:
        self.publisher.publish(trajectory_msg(self.trajectory, self.model.joint_names))
        self.sent_once = True
        if self.stretch_line:
            self.get_logger().info(self.stretch_line)
        self.get_logger().info(f"{self.p['motion']} over {self.trajectory.duration:g} s "
                               f"({self.trajectory.times.size} points) sent on "
                               f"{self.p['topic']}")

    def on_set_parameters(self, params) -> SetParametersResult:
        """A new time scaling or margin: retime now; refused (nothing changes) if it fails."""
        changes = {p.name: p.value for p in params if p.name in SCALING}
        if not changes:
            return SetParametersResult(successful=True)
        scaling = tuple(changes.get(name, old) for name, old in zip(SCALING, self.scaling))
        try:
            self._pending = (scaling, *self.prepare(*scaling))
        except TorqueControlError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def on_parameters_set(self, params) -> None:
        """Send the motion again with the accepted time scaling (once sent at all)."""
        if self._pending is None or not any(p.name in SCALING for p in params):
            return
        (self.scaling, self.trajectory, self.stretch_line), self._pending = self._pending, None
        if self.sent_once:
            self.send()

    def send_once_recorded(self) -> None:
        if node_runtime.matched_with(self, self.publisher, contract.RECORDER):
            self.destroy_timer(self.handshake)
            self.send()

    def _declare(self, model: RobotModel) -> dict:
        ro = dict(read_only=True)
        numbers = dict(read_only=True, dynamic_typing=True)
        p = declare(self, [
            ("topic", contract.TRAJECTORY_TOPIC, describe("where to send it", **ro)),
            ("motion", "sinusoid", describe(f"one of {', '.join(MOTIONS)}", **ro)),
            ("duration", 10.0, describe("length of the sinusoid or hold [s]",
                                        lower=1e-3, upper=1e6, **ro)),
            ("sample_dt", 0.01, describe("spacing of the trajectory points [s]",
                                         lower=1e-4, upper=10.0, **ro)),
            ("wait_for_recorder", False, describe("send once the recorder is matched",
                                                  **ro)),
            ("time_scaling", "none", describe(
                f"one of {', '.join(TIME_SCALINGS)}; limits: retimed so that the model's "
                "torque stays within time_scaling.torque_margin x torque_limits")),
            ("time_scaling.torque_margin", DEFAULT_TORQUE_MARGIN, describe(
                "fraction of torque_limits the retimed motion may need", lower=0.0,
                upper=1.0, lower_inclusive=False)),
            ("torque_limits", model.limits.effort.tolist(), describe(
                "symmetric torque limits of the time scaling [N m], 1 or n", lower=0.0,
                lower_inclusive=False, **numbers)),
        ])
        standard = standard_sinusoid(model, p["duration"])
        neutral = model.neutral().tolist()
        return {**p, **declare(self, [
            ("sinusoid.center", standard.q0.tolist(), describe("[rad], 1 or n", **numbers)),
            ("sinusoid.amplitude", standard.amplitude.tolist(),
             describe("[rad], 1 or n", **numbers)),
            ("sinusoid.frequency", (standard.omega / (2 * np.pi)).tolist(),
             describe("[Hz], 1 or n", **numbers)),
            ("sinusoid.phase", [0.0], describe("[rad], 1 or n", **numbers)),
            ("waypoints.times", [0.0, p["duration"]], describe("[s], increasing", **numbers)),
            ("waypoints.positions", neutral + neutral,
             describe("[rad], N x n row-major", **numbers)),
            ("hold.positions", neutral, describe("[rad], 1 or n", **numbers)),
        ])}


def main(args=None) -> int:
    return node_runtime.run(TrajectoryNode, args)
