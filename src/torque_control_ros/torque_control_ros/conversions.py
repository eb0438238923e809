"""Messages <-> core types. Time travels as integer nanoseconds (`contract.stamp_ns`);
seconds are `ns * 1e-9`.

Bad input raises `TorqueControlError` with a one-line reason (the nodes drop, count and
report the message); nothing here lets a NaN through.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration, Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from torque_control.errors import TorqueControlError
from torque_control.state_guard import StateRejected
from torque_control.trajectories import SampledTrajectory, from_points, joint_index
from torque_control_runs.array_layouts import dims
from torque_control_runs.contract import seconds_to_ns, split_ns, stamp_ns
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

def ns_to_time(ns: int) -> Time:
    sec, nanosec = split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


def ns_to_duration(ns: int) -> Duration:
    sec, nanosec = split_ns(ns)
    return Duration(sec=sec, nanosec=nanosec)


class JointStateReader:
    """Picks the controlled joints out of a JointState by name, in the model's order."""

    def __init__(self, joint_names):
        self.joint_names = tuple(joint_names)
        self._names: list[str] | None = None  # the last message's names, and their index map
        self._index: np.ndarray | None = None

    def read(self, msg: JointState) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of the controlled joints; raises TorqueControlError on bad input."""
        if msg.name != self._names:
            self._index = joint_index(self.joint_names, list(msg.name), "JointState")
            self._names = list(msg.name)
        n_msg = len(msg.name)
        if len(msg.position) != n_msg or len(msg.velocity) != n_msg:
            raise TorqueControlError(
                f"JointState has {n_msg} names, {len(msg.position)} positions and "
                f"{len(msg.velocity)} velocities")
        q = np.frombuffer(msg.position, dtype=float)[self._index]
        v = np.frombuffer(msg.velocity, dtype=float)[self._index]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise StateRejected("JointState has a non-finite position or velocity")
        return q, v


def command_order(joint_names, command_joints) -> np.ndarray:
    """For each of `command_joints` (the commanded controller's joint order, e.g. a
    ros2_control JointGroupEffortController's `joints`) its index in `joint_names`, so that
    `tau[order]` is the command in that order; each controlled joint exactly once."""
    joint_names, command_joints = list(joint_names), list(command_joints)
    if sorted(command_joints) != sorted(joint_names):
        raise TorqueControlError(f"command_joints: must name each controlled joint once, got "
                                 f"{command_joints}; controlled: {joint_names}")
    return np.array([joint_names.index(j) for j in command_joints], dtype=int)


def set_stamp(stamp, ns: int) -> None:
    stamp.sec, stamp.nanosec = split_ns(ns)


def joint_state(names, stamp_ns: int, position, velocity, effort) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.name = list(names)
    msg.position = np.asarray(position, dtype=float)
    msg.velocity = np.asarray(velocity, dtype=float)
    msg.effort = np.asarray(effort, dtype=float)
    return msg


def float_array(values, labels=()) -> Float64MultiArray:
    """Float64MultiArray; `labels` (label, size) per dimension (`array_layouts`)."""
    data = np.asarray(values, dtype=float).ravel()
    msg = Float64MultiArray(data=data)
    for label, size, stride in dims(labels):
        msg.layout.dim.append(MultiArrayDimension(label=label, size=size, stride=stride))
    return msg


def read_command(msg: Float64MultiArray, n: int) -> np.ndarray:
    """Effort command in joint order (forward effort controller layout)."""
    tau = np.array(msg.data, dtype=float)
    if tau.shape != (n,):
        raise TorqueControlError(f"command has {tau.size} values, expected {n}")
    if not np.all(np.isfinite(tau)):
        raise TorqueControlError("command has a non-finite value")
    return tau


def trajectory_msg(trajectory: SampledTrajectory, joint_names, start_ns: int = 0
                   ) -> JointTrajectory:
    """Every point with positions, velocities, accelerations; stamp 0 = start on receipt."""
    msg = JointTrajectory()
    msg.header.stamp = ns_to_time(start_ns)
    msg.joint_names = list(joint_names)
    for t, q, v, a in zip(trajectory.times, trajectory.positions, trajectory.velocities,
                          trajectory.accelerations):
        msg.points.append(JointTrajectoryPoint(
            positions=q, velocities=v, accelerations=a,
            time_from_start=ns_to_duration(seconds_to_ns(t))))
    return msg


def read_trajectory(msg: JointTrajectory, joint_names, limits) -> tuple[SampledTrajectory, int]:
    """(trajectory in the model's joint order, start stamp [ns], 0 = on first state); the
    checks are `trajectories.from_points`'."""
    points = msg.points
    trajectory = from_points(msg.joint_names, [stamp_ns(p.time_from_start) * 1e-9
                                               for p in points],
                             [p.positions for p in points], [p.velocities for p in points],
                             [p.accelerations for p in points], joint_names, limits)
    return trajectory, stamp_ns(msg.header.stamp)
