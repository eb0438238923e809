"""Messages <-> core types. Time travels as integer nanoseconds; seconds are `ns * 1e-9`.

Bad input raises `TorqueControlError` with a one-line reason (the nodes drop, count and
report the message); nothing here lets a NaN through.
"""

from __future__ import annotations

import array

import numpy as np
from builtin_interfaces.msg import Duration, Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from torque_control.errors import TorqueControlError
from torque_control.state_guard import StateRejected
from torque_control.trajectories import SampledTrajectory
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

NS = 1_000_000_000


def time_to_ns(stamp) -> int:
    """builtin_interfaces Time or Duration -> integer nanoseconds."""
    return stamp.sec * NS + stamp.nanosec


def ns_to_time(ns: int) -> Time:
    return Time(sec=ns // NS, nanosec=ns % NS)


def ns_to_duration(ns: int) -> Duration:
    return Duration(sec=ns // NS, nanosec=ns % NS)


def seconds_to_ns(t: float) -> int:
    return int(round(t * NS))


class JointStateReader:
    """Picks the controlled joints out of a JointState by name, in the model's order."""

    def __init__(self, joint_names):
        self.joint_names = tuple(joint_names)
        self._names: list[str] | None = None  # the last message's names, and their index map
        self._index: np.ndarray | None = None

    def read(self, msg: JointState) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of the controlled joints; raises TorqueControlError on bad input."""
        if msg.name != self._names:
            self._index = _index_by_name(self.joint_names, list(msg.name), "JointState")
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


def doubles(values) -> array.array:
    """A float64[] field's value that its setter takes without checking every element
    (setting numpy arrays costs ~39 us per JointState, array('d') ~6 us)."""
    return array.array("d", np.ascontiguousarray(values, dtype=float).tobytes())


def set_stamp(stamp, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(ns, NS)


def joint_state(names, stamp_ns: int, position, velocity, effort) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.name = list(names)
    msg.position = np.asarray(position, dtype=float)
    msg.velocity = np.asarray(velocity, dtype=float)
    msg.effort = np.asarray(effort, dtype=float)
    return msg


def float_array(values, labels=()) -> Float64MultiArray:
    """Float64MultiArray; `labels` (name, size) describe the blocks of a flat vector."""
    data = np.asarray(values, dtype=float).ravel()
    msg = Float64MultiArray(data=data)
    stride = data.size
    for label, size in labels:
        msg.layout.dim.append(MultiArrayDimension(label=label, size=size, stride=stride))
        stride = size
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
    """(trajectory in the model's joint order, start stamp [ns], 0 = on first state).

    Rejects unknown or missing joints, ragged points, non-increasing times, non-finite values
    and positions or velocities outside `limits` (`JointLimits`)."""
    if not msg.points:
        raise TorqueControlError("trajectory has no points")
    index = _index_by_name(joint_names, list(msg.joint_names), "trajectory")
    width = len(msg.joint_names)
    columns = {}
    for field in ("positions", "velocities", "accelerations"):
        sizes = {len(getattr(p, field)) for p in msg.points}
        if field != "positions" and sizes == {0}:
            continue  # omitted: at rest at every point
        if sizes != {width}:
            raise TorqueControlError(f"trajectory {field}: every point needs {width} values "
                                     f"(one per joint name), got sizes {sorted(sizes)}")
        columns[field] = np.array([getattr(p, field) for p in msg.points])[:, index]
    times = [time_to_ns(p.time_from_start) * 1e-9 for p in msg.points]
    trajectory = SampledTrajectory(times, columns["positions"], columns.get("velocities"),
                                   columns.get("accelerations"))
    _check_points_within(trajectory, joint_names, limits)
    return trajectory, time_to_ns(msg.header.stamp)


def _check_points_within(trajectory: SampledTrajectory, joint_names, limits) -> None:
    q, v = trajectory.positions, np.abs(trajectory.velocities)
    for what, bad in (("below the lower position limit", q < limits.lower),
                      ("above the upper position limit", q > limits.upper),
                      ("above the velocity limit", v > limits.velocity)):
        if np.any(bad):
            k, j = np.argwhere(bad)[0]
            raise TorqueControlError(f"trajectory point {k} of {joint_names[j]} is {what} "
                                     f"(t = {trajectory.times[k]:.3f} s)")


def _index_by_name(wanted, names: list[str], what: str) -> np.ndarray:
    if len(set(names)) != len(names):
        raise TorqueControlError(f"{what} repeats a joint name: {names}")
    unknown = sorted(set(names) - set(wanted)) if what == "trajectory" else []
    missing = [j for j in wanted if j not in names]
    if unknown or missing:
        raise TorqueControlError(f"{what} joints do not match the controlled joints: "
                                 f"unknown {unknown}, missing {missing}")
    return np.array([names.index(j) for j in wanted], dtype=int)
