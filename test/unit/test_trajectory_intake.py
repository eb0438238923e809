"""A received trajectory's intake (issue 10, item 5): `from_points` refuses negative times
and more than `max_points` points, reads (N, n) arrays as it reads per-point rows; the
quintic coefficients computed in blocks equal the whole-array formula; the CDR reader of
`cdr_decode` gives a JointTrajectory's points exactly as rclpy deserializes them (strided
arrays), and refuses a ragged point by its index and field wherever it is."""

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from numpy.testing import assert_array_equal
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from torque_control import trajectories
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.trajectories import from_points
from torque_control_runs.cdr_decode import trajectory_point_arrays

MODEL = RobotModel.from_urdf("iiwa")
NAMES = list(MODEL.joint_names)


def rows(count, seed=0):
    rng = np.random.default_rng(seed)
    q = MODEL.neutral() + rng.uniform(-0.1, 0.1, (count, MODEL.n))
    return q, rng.uniform(-0.1, 0.1, (count, MODEL.n)), rng.uniform(-1, 1, (count, MODEL.n))


def test_negative_times_and_too_many_points_are_refused():
    q, v, a = rows(3)
    with pytest.raises(TorqueControlError, match=r"point 0 has a negative time_from_start "
                                                 r"\(-0.5 s\)"):
        from_points(NAMES, [-0.5, 0.0, 1.0], q, v, a, NAMES, MODEL.limits)
    with pytest.raises(TorqueControlError, match="trajectory has 3 points, more than "
                                                 "max_trajectory_points 2"):
        from_points(NAMES, [0.0, 0.5, 1.0], q, v, a, NAMES, MODEL.limits, max_points=2)
    from_points(NAMES, [0.0, 0.5, 1.0], q, v, a, NAMES, MODEL.limits, max_points=3)


def test_arrays_and_rows_give_the_same_trajectory():
    q, v, a = rows(50)
    times = np.linspace(0.0, 4.9, 50)
    order = NAMES[::-1]  # the message's order differs from the model's
    from_arrays = from_points(order, times, q[:, ::-1], v[:, ::-1], a[:, ::-1], NAMES,
                              MODEL.limits)
    from_rows = from_points(order, list(times), q[:, ::-1].tolist(), v[:, ::-1].tolist(),
                            a[:, ::-1].tolist(), NAMES, MODEL.limits)
    for t in np.linspace(-0.1, 5.0, 37):
        for x, y in zip(from_arrays.sample(t), from_rows.sample(t)):
            assert_array_equal(x, y)
    with pytest.raises(TorqueControlError, match="velocities: every point needs 7 values"):
        from_points(NAMES, times, q, v[:, :3], a, NAMES, MODEL.limits)


def test_blocked_coefficients_equal_the_whole_array_formula(monkeypatch):
    q, v, a = rows(40)
    times = np.cumsum(np.random.default_rng(1).uniform(0.01, 0.2, 40))
    whole = trajectories._quintic_coefficients(times, q, v, a)
    monkeypatch.setattr(trajectories, "_COEFFICIENT_BLOCK", 7)
    assert_array_equal(trajectories._quintic_coefficients(times, q, v, a), whole)


def message(count, width, with_rates=True, ragged_at=None, frame_id="ab"):
    msg = JointTrajectory(joint_names=[f"j{i}" for i in range(width)])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 5
    msg.header.frame_id = frame_id
    rng = np.random.default_rng(count * 31 + width)
    for k in range(count):
        point = JointTrajectoryPoint(positions=rng.normal(size=width).tolist(),
                                     time_from_start=Duration(sec=k, nanosec=7 * k))
        if with_rates:
            point.velocities = rng.normal(size=width).tolist()
            point.accelerations = rng.normal(size=width).tolist()
        if k == ragged_at:
            point.velocities = [1.0]
        msg.points.append(point)
    return msg


@pytest.mark.parametrize("count, width, with_rates, ragged_at, frame_id", [
    (5, 7, True, None, "ab"), (6, 7, False, None, "ab"), (1, 7, True, None, ""),
    (2, 3, True, None, "abc"), (3, 3, False, None, "a"), (7, 2, True, None, "abcd"),
    (6, 1, False, None, "abcd"), (0, 7, True, None, "")])
def test_the_cdr_reader_gives_the_points_rclpy_gives(count, width, with_rates, ragged_at,
                                                     frame_id):
    msg = message(count, width, with_rates, ragged_at, frame_id)
    stamp, names, times, q, v, a = trajectory_point_arrays(bytes(serialize_message(msg)))
    assert stamp == (3, 5) and names == list(msg.joint_names)
    assert all(isinstance(rows, np.ndarray) and len(rows) == count for rows in (q, v, a))
    for k, point in enumerate(msg.points):
        assert times[k] == (point.time_from_start.sec * 10**9
                            + point.time_from_start.nanosec) * 1e-9
        for got, want in ((q, point.positions), (v, point.velocities),
                          (a, point.accelerations)):
            assert_array_equal(np.asarray(got[k]), np.asarray(want))


@pytest.mark.parametrize("count, ragged_at", [(9, 4), (9, 8), (9, 1), (9, 2), (3, 2), (2, 1)])
def test_a_ragged_point_is_refused_by_its_index_wherever_it_is(count, ragged_at):
    raw = bytes(serialize_message(message(count, 7, ragged_at=ragged_at)))
    with pytest.raises(TorqueControlError, match=f"trajectory velocities: point {ragged_at} "
                       "has 1 values, point 0 has 7"):
        trajectory_point_arrays(raw)


def test_the_count_is_checked_before_the_points_are_read():
    raw = bytes(serialize_message(message(4, 7)))
    seen = []
    trajectory_point_arrays(raw, seen.append)
    assert seen == [4]
    with pytest.raises(TorqueControlError, match="more than max_trajectory_points 3"):
        trajectory_point_arrays(raw, lambda n: trajectories.check_point_count(n, 3))
    with pytest.raises(ValueError):
        trajectory_point_arrays(raw[:len(raw) // 2])
