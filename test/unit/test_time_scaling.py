"""Time scaling (docs/math.md section 10): TOPP-RA's retiming keeps the model's inverse dynamics
within margin x torque limits, the velocities within their limits, the geometric path, and joins
periods continuously; a path infeasible at rest is refused in one line naming joint and point."""

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.time_scaling import common_period, retime
from torque_control.trajectories import Sinusoid, point_to_point, standard_sinusoid
from torque_control_sim.generated_arms import write_arm
from torque_control_sim.scenarios import build_scenario

# TOPP-RA bounds the torque at its gridpoints (0.01 s of path time apart, interpolation
# scheme); between them, and through the quintic Hermite between samples, it may exceed the
# bound by a little: 1 % of the bound is allowed (measured: 0.005 % on the iiwa).
TORQUE_TOLERANCE = 0.01
MARGIN = 0.95  # `saturation` puts gravity at 0.92 (iiwa) and 0.97 (Panda) of the limit


@pytest.fixture(scope="module")
def iiwa_saturation():
    return build_scenario("saturation", "iiwa")


def _torque_ratio(model, retimed, limits):
    t = retimed.trajectory
    tau = np.array([model.inverse_dynamics(q, v, a)
                    for q, v, a in zip(t.positions, t.velocities, t.accelerations)])
    return np.abs(tau) / (retimed.margin * limits)


def _check_retimed(model, path, retimed, limits):
    """Torque and velocity within bounds; positions on the path; v = dq/dt; stretch >= 1."""
    t = retimed.trajectory
    assert _torque_ratio(model, retimed, limits).max() <= 1.0 + TORQUE_TOLERANCE
    assert np.all(np.abs(t.velocities) <= model.limits.velocity * (1.0 + 1e-6))
    assert retimed.stretch >= 1.0 and retimed.duration == pytest.approx(t.duration)
    # the same geometric path: q(t') = q_path(s(t')) at the samples, and between them up to
    # the quintic's error where TOPP-RA switches sdd (bang-bang: a jumps), <= dt^2 x the jump
    dt, jump = np.diff(t.times).max(), np.abs(np.diff(t.accelerations, axis=0)).max()
    q_path = np.array([path.sample(retimed.path_time(x))[0] for x in t.times[::7]])
    assert_allclose(t.positions[::7], q_path, atol=1e-12)
    mid = 0.5 * (t.times[:-1] + t.times[1:])[::7]
    q_mid = np.array([t.sample(x)[0] for x in mid])
    q_path = np.array([path.sample(retimed.path_time(x))[0] for x in mid])
    assert_allclose(q_mid, q_path, atol=dt * dt * jump + 1e-9)
    # the velocities are the derivative of the positions: central differences over 2 dt are
    # off by at most dt/4 x the jump in a, plus O(dt^2)
    v_fd = (t.positions[2:] - t.positions[:-2]) / (t.times[2:] - t.times[:-2])[:, None]
    assert_allclose(v_fd, t.velocities[1:-1], atol=0.5 * dt * jump + 1e-5)
    # s(t) is monotone and ends at the path's end
    s = np.array([retimed.path_time(x) for x in t.times])
    assert np.all(np.diff(s) >= 0.0) and s[-1] == pytest.approx(path.duration, abs=1e-9)


def test_iiwa_saturation_retimed_within_the_bounds(iiwa_saturation):
    model, limits = iiwa_saturation.nominal, iiwa_saturation.torque_limits
    path = standard_sinusoid(model, 5.0)
    original = path.to_points(1e-3)
    ratio = np.array([np.abs(model.inverse_dynamics(q, v, a)) / (MARGIN * limits) for q, v, a
                      in zip(original.positions, original.velocities, original.accelerations)])
    assert ratio.max() > 1.1  # the original motion needs more than the bound
    retimed = retime(path, model, limits, MARGIN)
    _check_retimed(model, path, retimed, limits)
    assert 1.05 < retimed.stretch < 2.0
    # it starts at the path's own speed (feasible there) and on the path's first point
    assert_allclose(retimed.trajectory.velocities[0], path.sample(0.0)[1], atol=1e-12)


def test_a_motion_feasible_at_full_speed_is_unchanged():
    model = RobotModel.from_urdf("iiwa")
    path = standard_sinusoid(model, 4.0)
    retimed = retime(path, model)  # the model's own limits: within 0.6 of them (sizing)
    # sd = 1 up to TOPP-RA's own tolerance on its bound on sd^2
    assert retimed.stretch == pytest.approx(1.0, abs=1e-7)
    original = path.to_points(1e-3)
    assert_allclose(retimed.trajectory.positions, original.positions, atol=1e-6)
    assert_allclose(retimed.trajectory.velocities, original.velocities, atol=1e-6)


def test_periodic_motion_joins_up_across_periods(iiwa_saturation):
    model, limits = iiwa_saturation.nominal, iiwa_saturation.torque_limits
    standard = standard_sinusoid(model)
    path = Sinusoid(standard.q0, standard.amplitude, [0.5, 1.0] * 3 + [0.5], 0.0, 5.0)
    assert common_period(path) == pytest.approx(2.0)
    retimed = retime(path, model, limits, MARGIN)
    _check_retimed(model, path, retimed, limits)
    assert retimed.period == pytest.approx(2.0) and retimed.stretch > 1.05
    t = retimed.trajectory
    span = retimed.retimed_period
    assert 2 * span < retimed.duration < 3 * span
    # one retimed period repeats: s(t + span) = s(t) + T
    for x in np.linspace(0.0, retimed.duration - span, 9):
        assert retimed.path_time(x + span) == pytest.approx(retimed.path_time(x) + 2.0,
                                                            abs=1e-9)
    # continuous where periods join: q, v, a just before and after each join
    h = 1e-3
    for join in (span, 2 * span):
        before, after = t.sample(join - h), t.sample(join + h)
        scale = [np.abs(x).max() for x in (t.positions, t.velocities, t.accelerations)]
        for b, a, size in zip(before, after, scale):
            assert np.abs(a - b).max() <= 0.02 * size


def test_panda_and_generated_arm(tmp_path):
    arm = write_arm(str(tmp_path), "arm3")
    for robot, margin in (("panda", 0.99), (arm, 0.99)):
        scenario = build_scenario("saturation", robot)
        model, limits = scenario.nominal, scenario.torque_limits
        path = standard_sinusoid(model, 5.0)
        retimed = retime(path, model, limits, margin)
        _check_retimed(model, path, retimed, limits)


def test_sampled_path_and_acceleration_limits(iiwa_saturation):
    model, limits = iiwa_saturation.nominal, iiwa_saturation.torque_limits
    start, end = model.neutral(), model.neutral() + 0.6
    path = point_to_point([0.0, 1.5], [start, end])
    alim = np.full(model.n, 0.5)
    retimed = retime(path, model, limits, MARGIN, acceleration_limits=alim)
    _check_retimed(model, path, retimed, limits)
    assert np.abs(retimed.trajectory.accelerations).max() <= 0.5 * (1.0 + TORQUE_TOLERANCE)
    assert retimed.stretch > 1.5  # the original peaks at 5.77 x 0.6 / 1.5^2 = 1.54 rad/s^2
    assert_allclose(retimed.trajectory.positions[[0, -1]], [start, end], atol=1e-12)


def test_infeasible_at_rest_names_the_joint_and_the_point(iiwa_saturation):
    model, limits = iiwa_saturation.nominal, iiwa_saturation.torque_limits
    with pytest.raises(TorqueControlError) as error:
        retime(standard_sinusoid(model, 5.0), model, limits, 0.8)
    message = str(error.value)
    assert "\n" not in message
    match = re.search(r"no timing keeps (\S+) within 0.8 x its torque limit: gravity alone "
                      r"needs ([\d.]+) N m > ([\d.]+) N m \(limit ([\d.]+)\) at path time "
                      r"([\d.]+) s, q = \[(.*)\] rad", message)
    assert match, message
    joint, needed, bound, limit, s = match.group(1), *map(float, match.group(2, 3, 4, 5))
    j = model.joint_names.index(joint)
    assert bound == pytest.approx(0.8 * limit, rel=1e-3) and limit == pytest.approx(limits[j],
                                                                                    rel=1e-3)
    q = np.array([float(x) for x in match.group(6).split(",")])
    assert_allclose(q, standard_sinusoid(model, 5.0).sample(s)[0], atol=2e-3)
    assert abs(model.gravity(q)[j]) == pytest.approx(needed, rel=1e-2)


@pytest.mark.parametrize("margin", [0.0, -0.5, 1.2, float("nan"), "high", True, None])
def test_bad_margin_is_refused(iiwa_saturation, margin):
    model = iiwa_saturation.nominal
    with pytest.raises(TorqueControlError,
                       match=r"time_scaling.torque_margin: must be in \(0, 1\]"):
        retime(standard_sinusoid(model, 1.0), model, margin=margin)


@pytest.mark.parametrize("limits", [[10.0, 20.0], -1.0, [0.0] * 7, [np.inf] * 7])
def test_bad_torque_limits_are_refused(iiwa_saturation, limits):
    model = iiwa_saturation.nominal
    with pytest.raises(TorqueControlError, match=r"torque_limits must be 7 finite values > 0"):
        retime(standard_sinusoid(model, 1.0), model, limits)


def test_bad_acceleration_limits_are_refused(iiwa_saturation):
    model = iiwa_saturation.nominal
    with pytest.raises(TorqueControlError, match=r"acceleration_limits must be 7 finite"):
        retime(standard_sinusoid(model, 1.0), model, acceleration_limits=[1.0, -1.0])


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan")])
def test_bad_sampling_period_is_refused(iiwa_saturation, dt):
    model = iiwa_saturation.nominal
    with pytest.raises(TorqueControlError, match=r"sampling period must be > 0 s"):
        retime(standard_sinusoid(model, 1.0), model, dt=dt)


def test_common_period():
    assert common_period(Sinusoid([0.0, 0.0], [1.0, 1.0], [0.2, 0.25], duration=20.0)) == \
        pytest.approx(20.0)
    assert common_period(Sinusoid([0.0, 0.0], [1.0, 1.0], [0.2, 0.25], duration=10.0)) is None
    assert common_period(Sinusoid([0.0], [1.0], [np.sqrt(2.0)], duration=100.0)) is None
    assert common_period(point_to_point([0.0, 1.0], [[0.0], [1.0]])) is None
