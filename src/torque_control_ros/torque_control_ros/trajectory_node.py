"""`trajectory`: sends the configured motion once, as a joint_trajectory_controller client.

`trajectory_msgs/JointTrajectory` (positions, velocities, accelerations, time_from_start;
header stamp 0 = "start at the controller's next state") on `topic`, reliable and transient
local so that a controller started later still receives it. Motions (`motion`):
- `sinusoid`: q_d = center + amplitude sin(2 pi frequency t + phase); unset amplitude and
  frequency give the project's standard sinusoid (`trajectories.standard_sinusoid`);
- `waypoints`: `waypoints.positions` (N x n, row-major) reached at `waypoints.times`, at rest
  at each, quintic in between;
- `hold`: stay at `hold.positions` (unset = the model's neutral posture).
The motion is sampled every `sample_dt` with its analytic q, v, a (`to_points`).
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.trajectories import Sinusoid, hold, point_to_point, standard_sinusoid
from trajectory_msgs.msg import JointTrajectory

from . import node_runtime
from .conversions import trajectory_msg
from .params import declare, describe, joint_vector

MOTIONS = ("sinusoid", "waypoints", "hold")
DOUBLES = Parameter.Type.DOUBLE_ARRAY


def build_motion(model: RobotModel, p: dict):
    """The configured motion (see module docstring) from parameter values."""
    n = model.n
    if p["motion"] == "sinusoid":
        standard = standard_sinusoid(model, p["duration"])
        if not any(p[f"sinusoid.{k}"] for k in ("center", "amplitude", "frequency", "phase")):
            return standard
        return Sinusoid(joint_vector("sinusoid.center", p["sinusoid.center"], n, standard.q0),
                        joint_vector("sinusoid.amplitude", p["sinusoid.amplitude"], n,
                                     standard.amplitude),
                        joint_vector("sinusoid.frequency", p["sinusoid.frequency"], n,
                                     standard.omega / (2 * np.pi)),
                        joint_vector("sinusoid.phase", p["sinusoid.phase"], n, np.zeros(n)),
                        p["duration"])
    if p["motion"] == "waypoints":
        times = np.asarray(p["waypoints.times"], dtype=float)
        positions = np.asarray(p["waypoints.positions"], dtype=float)
        if times.size == 0 or positions.size != times.size * n:
            raise TorqueControlError(f"waypoints.positions: expected {times.size} x {n} "
                                     f"values (one row per time), got {positions.size}")
        return point_to_point(times, positions.reshape(times.size, n))
    if p["motion"] == "hold":
        return hold(joint_vector("hold.positions", p["hold.positions"], n, model.neutral()),
                    p["duration"])
    raise TorqueControlError(f"motion: unknown {p['motion']!r}; use one of {MOTIONS}")


class TrajectoryNode(Node):
    def __init__(self):
        super().__init__("trajectory")
        self.executor_name = node_runtime.declare_executor(self)
        p = self._declare()
        model = RobotModel.from_urdf(p["robot"], p["joints"] or None)
        motion = build_motion(model, p)
        motion.check_limits(model.limits, joint_names=model.joint_names)
        self.trajectory = motion.to_points(p["sample_dt"])
        self.publisher = self.create_publisher(JointTrajectory, p["topic"],
                                               node_runtime.LATCHED_QOS)
        self.publisher.publish(trajectory_msg(self.trajectory, model.joint_names))
        self.get_logger().info(
            f"{p['motion']} over {self.trajectory.duration:g} s "
            f"({self.trajectory.times.size} points) sent on {p['topic']}")

    def _declare(self) -> dict:
        ro = dict(read_only=True)
        specs = [
            ("robot", "iiwa", describe("robot name (torque_control.robots) or URDF path", **ro)),
            ("joints", Parameter.Type.STRING_ARRAY,
             describe("controlled joints; unset = the robot's own list", **ro)),
            ("topic", "/controller/joint_trajectory", describe("where to send it", **ro)),
            ("motion", "sinusoid", describe(f"one of {', '.join(MOTIONS)}", **ro)),
            ("duration", 10.0, describe("length of the sinusoid or hold [s]",
                                        lower=1e-3, upper=1e6, **ro)),
            ("sample_dt", 0.01, describe("spacing of the trajectory points [s]",
                                         lower=1e-4, upper=10.0, **ro)),
            ("sinusoid.center", DOUBLES, describe("[rad]; unset = standard", **ro)),
            ("sinusoid.amplitude", DOUBLES, describe("[rad]; unset = standard", **ro)),
            ("sinusoid.frequency", DOUBLES, describe("[Hz]; unset = standard", **ro)),
            ("sinusoid.phase", DOUBLES, describe("[rad]; unset = 0", **ro)),
            ("waypoints.times", DOUBLES, describe("[s], increasing", **ro)),
            ("waypoints.positions", DOUBLES, describe("[rad], N x n row-major", **ro)),
            ("hold.positions", DOUBLES, describe("[rad]; unset = neutral posture", **ro)),
        ]
        return declare(self, specs)


def main(args=None) -> int:
    return node_runtime.run(TrajectoryNode, args)
