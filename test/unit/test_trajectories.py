"""Trajectories: analytic derivatives, quintic Hermite sampling, limit checks, validation."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.trajectories import (SampledTrajectory, Sinusoid, hold, point_to_point,
                                         standard_sinusoid)


@pytest.fixture(scope="module")
def iiwa():
    return RobotModel.from_urdf("iiwa")


@pytest.fixture(scope="module")
def sampled(iiwa):
    return standard_sinusoid(iiwa, 4.0).to_points(0.05)


def _finite_difference(trajectory, t, h=1e-5):
    qp, vp, _ = trajectory.sample(t + h)
    qm, vm, _ = trajectory.sample(t - h)
    return (qp - qm) / (2 * h), (vp - vm) / (2 * h)


@settings(max_examples=50, deadline=None)
@given(t=st.floats(0.001, 9.999))
def test_sinusoid_derivatives_match_finite_differences(t):
    trajectory = Sinusoid([0.1, -0.2], [0.5, 0.3], [0.4, 1.1], [0.0, 1.0])
    _, v, a = trajectory.sample(t)
    v_fd, a_fd = _finite_difference(trajectory, t)
    assert_allclose(v_fd, v, atol=1e-8)
    assert_allclose(a_fd, a, atol=1e-5)


@settings(max_examples=50, deadline=None)
@given(t=st.floats(0.001, 3.999))
def test_sampled_derivatives_match_finite_differences(sampled, t):
    _, v, a = sampled.sample(t)
    v_fd, a_fd = _finite_difference(sampled, t, h=1e-6)
    assert_allclose(v_fd, v, atol=1e-7)
    assert_allclose(a_fd, a, atol=1e-4)


def test_sampled_equals_analytic_at_points_and_is_close_between(iiwa, sampled):
    analytic = standard_sinusoid(iiwa, 4.0)
    for k, t in enumerate(sampled.times):
        for got, want in zip(sampled.sample(t), (sampled.positions[k], sampled.velocities[k],
                                                 sampled.accelerations[k])):
            assert_allclose(got, want, rtol=0, atol=0)
        assert_allclose(sampled.positions[k], analytic.sample(t)[0], rtol=0, atol=1e-15)
    for t in np.linspace(0.0, 4.0, 333):  # between points: interpolation error O(h^6)
        for got, want, tol in zip(sampled.sample(t), analytic.sample(t), (1e-8, 1e-6, 1e-4)):
            assert_allclose(got, want, atol=tol)


def test_sampled_is_continuous_at_the_points(sampled):
    for t in sampled.times[1:-1]:
        left, right = sampled.sample(t - 1e-10), sampled.sample(t + 1e-10)
        for lo, hi in zip(left, right):
            assert_allclose(lo, hi, atol=1e-8)


def test_point_to_point_rests_at_waypoints_or_takes_given_velocity():
    times, waypoints = [0.0, 1.0, 3.0], [[0.0, 1.0], [0.5, -1.0], [0.2, 0.0]]
    rest = point_to_point(times, waypoints)
    for t, w in zip(times, waypoints):
        q, v, a = rest.sample(t)
        assert_allclose(q, w)
        assert_allclose(v, 0.0, atol=1e-12)
        assert_allclose(a, 0.0, atol=1e-12)
    q_mid = rest.sample(0.5)[0]
    assert np.all((q_mid > -1.0) & (q_mid < 1.0))
    velocities = [[0.0, 0.0], [0.3, -0.4], [0.0, 0.0]]
    moving = point_to_point(times, waypoints, velocities)
    assert_allclose(moving.sample(1.0)[1], [0.3, -0.4])
    assert_allclose(moving.sample(1.0 - 1e-9)[1], [0.3, -0.4], atol=1e-6)


def test_hold_and_beyond_the_end_hold_position():
    trajectory = hold([0.3, -0.1], 2.0)
    for t in (0.0, 1.0, 2.0, 5.0):
        q, v, a = trajectory.sample(t)
        assert_allclose(q, [0.3, -0.1])
        assert_allclose(v, 0.0)
        assert_allclose(a, 0.0)
    moving = point_to_point([0.0, 1.0], [[0.0], [1.0]], [[0.0], [2.0]])
    q, v, a = moving.sample(1.5)
    assert_allclose((q, v, a), ([1.0], [0.0], [0.0]))


@pytest.mark.parametrize("robot", ["iiwa", "panda"])
def test_standard_sinusoid_is_within_limits_and_moves_every_joint(robot):
    model = RobotModel.from_urdf(robot)
    trajectory = standard_sinusoid(model)
    trajectory.check_limits(model.limits, joint_names=model.joint_names)
    assert np.all(trajectory.amplitude > 0.3)
    assert len(set(np.round(trajectory.omega, 6))) == model.n  # distinct frequencies


def test_check_limits_names_the_joint_and_the_limit(iiwa):
    fast = Sinusoid(np.zeros(7), [0.1, 1.0, 0, 0, 0, 0, 0], 1.0, duration=2.0)
    with pytest.raises(TorqueControlError, match="velocity limit of lbr_iiwa_joint_2") as info:
        fast.check_limits(dataclasses.replace(iiwa.limits, velocity=np.full(7, 5.0)),
                          joint_names=iiwa.joint_names)
    assert "\n" not in str(info.value)
    far = Sinusoid(np.zeros(7), [0, 0, 0, 0, 0, 0, 3.1], 0.1, duration=5.0)
    with pytest.raises(TorqueControlError, match="upper position limit of lbr_iiwa_joint_7"):
        far.check_limits(iiwa.limits, joint_names=iiwa.joint_names)
    with pytest.raises(TorqueControlError, match="lower position limit of joint 7"):
        Sinusoid(np.zeros(7), [0, 0, 0, 0, 0, 0, -3.1], 0.1, duration=5.0).check_limits(
            iiwa.limits)
    with pytest.raises(TorqueControlError, match="acceleration limit of lbr_iiwa_joint_2"):
        fast.check_limits(iiwa.limits, max_acceleration=10.0, joint_names=iiwa.joint_names)


@pytest.mark.parametrize("args, message", [
    (([0.0, 1.0, 1.0], np.zeros((3, 2))), "times must increase"),
    (([0.0, 1.0], np.zeros((3, 2))), "2 times but 3 positions"),
    (([0.0, np.nan], np.zeros((2, 2))), "times must be finite"),
    (([0.0, 1.0], [[0.0, 1.0], [np.inf, 0.0]]), "positions must be finite"),
    (([0.0, 1.0], np.zeros((2, 2)), np.zeros((2, 3))), "velocities have shape"),
    (([0.0, 1.0], np.zeros(2)), "positions must be a 2-d array"),
    (([0.0, 1.0], [["a", "b"], ["c", "d"]]), "positions must be numbers"),
])
def test_sampled_trajectory_rejects_bad_input(args, message):
    with pytest.raises(TorqueControlError, match=message) as info:
        SampledTrajectory(*args)
    assert "\n" not in str(info.value)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), points=st.integers(2, 8))
def test_any_points_are_reproduced_and_joined_smoothly(seed, points):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.05, 1.0, points))
    q, v, a = (rng.uniform(-1.0, 1.0, (points, 3)) for _ in range(3))
    trajectory = SampledTrajectory(times, q, v, a)
    for k, t in enumerate(times):
        assert_allclose(trajectory.sample(t), (q[k], v[k], a[k]), rtol=0, atol=0)
        if 0 < k:  # the segment ending at t_k arrives at the point's q, v, a
            assert_allclose(trajectory.sample(t - 1e-12), (q[k], v[k], a[k]), atol=1e-6)
