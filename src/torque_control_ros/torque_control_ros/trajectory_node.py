"""`trajectory`: sends the configured motion, as a joint_trajectory_controller client.

`trajectory_msgs/JointTrajectory` (positions, velocities, accelerations, time_from_start;
header stamp 0 = "start at the controller's next state") on `topic`, reliable and transient
local so that a controller started later still receives it. Motions (`motion`):
- `sinusoid`: q_d = center + amplitude sin(2 pi frequency t + phase); the defaults are the
  project's standard sinusoid (`trajectories.standard_sinusoid`);
- `waypoints`: `waypoints.positions` (N x n, row-major) reached at `waypoints.times`, at rest
  at each, quintic in between (default: stay at the neutral posture);
- `hold`: stay at `hold.positions` for `duration`;
- `excitation`: the file `excitation.file` of `torque-control excitation` (identification,
  docs/identify.md), over its own duration.
Every parameter is a setting of `torque_control.trajectory_settings` (declared from it,
checked by it). The motion is checked against the joint limits, then sampled every
`sample_dt` with its analytic q, v, a; with `time_scaling: limits` it is retimed along its
path (`torque_control.time_scaling.retime`, TOPP-RA) so that the model's torque stays within
`time_scaling.torque_margin` x `torque_limits`, and the stretch is logged.

Live: a new `time_scaling` or margin is retimed at once (a value the motion cannot be retimed
with is refused with the reason). With a controller publishing `reference_topic`, the node
reads its next `~/reference` (stamp, q_d, v_d), locates it on the trajectory sent, and the
new trajectory continues from the path point reached (`timing_switch.switch`): the old
points from `time_scaling.switch_lead` before that reference to as long after it, then the
new timing; stamped where its first point is on the state clock, so q_d does not jump
(docs/math.md section 10). Without one it is sent whole, stamped 0. With
`wait_for_recorder` the first is sent once the recorder is matched on the topic.
"""

from __future__ import annotations

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from torque_control import trajectory_settings as table
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.time_scaling import retime
from torque_control.timing_switch import Unscaled, locate, switch, timed
from torque_control.trajectories import Sinusoid, hold, point_to_point, standard_sinusoid
from torque_control.value_rules import joint_vector
from torque_control_runs import contract
from torque_control_runs.cdr_decode import JointStateArrays
from trajectory_msgs.msg import JointTrajectory

from . import node_runtime
from .conversions import trajectory_msg
from .params import declare, parameters

SCALING = ("time_scaling", "time_scaling.torque_margin")  # a change retimes
NS = 1_000_000_000
# A switch's reader keeps the newest reference only: the one taken is current.
NEWEST_ONLY = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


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
    if p["motion"] == "excitation":
        if not p["excitation.file"]:
            raise TorqueControlError("excitation.file: not set (motion: excitation needs the "
                                     "file `torque-control excitation` wrote)")
        from torque_control_runs.commands.excitation import load

        return load(p["excitation.file"], model)
    return hold(joint_vector("hold.positions", p["hold.positions"], n), p["duration"])


def declare_settings(node) -> tuple[RobotModel, dict]:
    """Declare every setting of `trajectory_settings` on `node`, checked: (model, values)."""
    robot = table.BY_NAME["robot"].check(declare(node, parameters(
        ("robot",), table=table.BY_NAME))["robot"])
    model = RobotModel.from_urdf(robot)
    joints = table.BY_NAME["joints"].check(declare(node, parameters(
        ("joints",), {"joints": list(model.joint_names)}, table.BY_NAME))["joints"])
    if tuple(joints) != model.joint_names:
        model = RobotModel.from_urdf(robot, list(joints))
    first = declare(node, parameters(("duration",), table=table.BY_NAME))
    duration = table.BY_NAME["duration"].check(first["duration"])
    standard, neutral = standard_sinusoid(model, duration), model.neutral().tolist()
    defaults = {
        "topic": contract.TRAJECTORY_TOPIC, "reference_topic": contract.REFERENCE_TOPIC,
        "torque_limits": model.limits.effort.tolist(),
        "sinusoid.center": standard.q0.tolist(), "sinusoid.amplitude": standard.amplitude.tolist(),
        "sinusoid.frequency": (standard.omega / (2 * np.pi)).tolist(),
        "waypoints.times": [0.0, duration], "waypoints.positions": neutral + neutral,
        "hold.positions": neutral}
    rest = [s.name for s in table.TRAJECTORY if s.name not in ("robot", "joints", "duration")]
    values = {**first, **declare(node, parameters(rest, defaults, table.BY_NAME))}
    return model, {"robot": robot, "joints": joints, **table.check(values, model.n)}


class TrajectoryNode(Node):
    def __init__(self):
        super().__init__("trajectory")
        self.executor_name = node_runtime.declare_executor(self)
        model, p = declare_settings(self)
        self.model, self.p = model, p
        self.motion = build_motion(model, p)
        self.motion.check_limits(model.limits, joint_names=model.joint_names)
        self.torque_limits = joint_vector("torque_limits", p["torque_limits"], model.n)
        self.scaling = tuple(p[name] for name in SCALING)
        self.timing, self.stretch_line = self.prepare(*self.scaling)
        self.lead = p["time_scaling.switch_lead"]
        self.sent = None       # the Timed last sent
        self._pending = None
        self._reference = None  # the reference reader while a switch waits for one
        self.publisher = self.create_publisher(JointTrajectory, p["topic"],
                                               node_runtime.LATCHED_QOS)
        self._decode = JointStateArrays()
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        if p["wait_for_recorder"]:
            self.handshake = self.create_timer(0.05, self.send_once_recorded)
        else:
            self.send_whole()

    def prepare(self, scaling: str, margin: float):
        """(the timing, Unscaled or Retimed; the stretch's log line or None)."""
        if scaling == "none":
            return Unscaled(self.motion.duration), None
        retimed = retime(self.motion, self.model, self.torque_limits, margin,
                         dt=self.p["sample_dt"])
        return retimed, retimed.summary()

    def _sampled(self):
        if isinstance(self.timing, Unscaled):
            return self.motion.to_points(self.p["sample_dt"])
        return self.timing.trajectory

    def send_whole(self) -> None:
        """The motion from its start, stamped 0 (the controller's next state)."""
        self.sent = timed(self._sampled(), self.timing)
        self._publish(0, f"{self.p['motion']} over {self.sent.trajectory.duration:g} s")

    def send_switched(self, stamp: int, tau: float) -> None:
        """The new timing from the path point reached: the controller's reference stamped
        `stamp` [ns] is at `tau` [s] of the trajectory sent."""
        switched = switch(self.motion, self.sent, tau, self.timing, self.lead,
                          self.p["sample_dt"])
        start = max(stamp - round(tau * NS) + round(switched.offset * NS), 1)  # 0: next state
        self.sent = switched.timed
        self._publish(start, f"{self.scaling[0]} timing from path time "
                             f"{switched.path_time:.3f} s at state time "
                             f"{(start * 1e-9 + switched.switch):.3f} s")

    def _publish(self, start_ns: int, what: str) -> None:
        trajectory = self.sent.trajectory
        self.publisher.publish(trajectory_msg(trajectory, self.model.joint_names, start_ns))
        if self.stretch_line:
            self.get_logger().info(self.stretch_line)
        self.get_logger().info(f"{what} ({trajectory.times.size} points over "
                               f"{trajectory.duration:g} s) sent on {self.p['topic']}")

    def on_reference(self, raw: bytes) -> None:
        """A switch's reference: located on the trajectory sent (`timing_switch.locate`:
        where the controller is on it, its state clock; a start it shifted after a clock
        restart included), then the reader goes (nothing is read between switches)."""
        stamp, names, position, velocity = self._decode(raw)[:4]
        if self._reference is None or tuple(names) != self.model.joint_names:
            return
        self.destroy_subscription(self._reference)
        self._reference = None
        tau = locate(self.sent.trajectory, position, velocity)
        if tau is None:
            self.get_logger().warn("the controller's reference is not on the trajectory "
                                   "sent: the new one goes from its start")
            self.send_whole()
        else:
            self.send_switched(stamp, tau)

    def on_set_parameters(self, params) -> SetParametersResult:
        """A live setting checked (`Setting.check`); a new time scaling or margin retimed
        now: refused (nothing changes) if it fails."""
        try:
            values = table.check({p.name: p.value for p in params if p.name in table.LIVE},
                                 self.model.n)
            changes = {name: value for name, value in values.items() if name in SCALING}
            if changes:
                scaling = tuple(changes.get(name, old)
                                for name, old in zip(SCALING, self.scaling))
                self._pending = (scaling, *self.prepare(*scaling))
        except TorqueControlError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def on_parameters_set(self, params) -> None:
        """Send the motion with the accepted time scaling (once sent at all)."""
        for p in params:
            if p.name == "time_scaling.switch_lead":
                self.lead = float(p.value)
        if self._pending is None or not any(p.name in SCALING for p in params):
            return
        (self.scaling, self.timing, self.stretch_line), self._pending = self._pending, None
        if self.sent is None:
            return
        if self.count_publishers(self.p["reference_topic"]) == 0:
            self.send_whole()  # no controller follows it (yet): from its start
        elif self._reference is None:  # a new reader: it takes only references sent from now
            self._reference = self.create_subscription(
                JointState, self.p["reference_topic"], self.on_reference, NEWEST_ONLY, raw=True)

    def send_once_recorded(self) -> None:
        if node_runtime.matched_with(self, self.publisher, contract.RECORDER):
            self.destroy_timer(self.handshake)
            self.send_whole()


def main(args=None) -> int:
    return node_runtime.run(TrajectoryNode, args)
