"""The excitation trajectory (issue 23, item 2): the series' derivatives are its v and a, it
starts and ends at rest, the optimised one stays within margin x the limits and is better
conditioned than where it started; bad input is refused naming the thing."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control.errors import TorqueControlError
from torque_control.excitation import FourierExcitation, _coefficients, optimise_excitation
from torque_control.model import RobotModel


@pytest.fixture(scope="module")
def iiwa():
    return RobotModel.from_urdf("iiwa")


def series(n=3, harmonics=4, period=5.0, periods=2, seed=0):
    x = np.random.default_rng(seed).standard_normal(2 * n * (harmonics - 1))
    return FourierExcitation(np.linspace(-0.5, 0.5, n), *_coefficients(x, n, harmonics),
                             period, periods)


def test_the_series_derivatives_are_its_velocity_and_acceleration():
    traj, h = series(), 1e-5
    for t in np.linspace(0.1, traj.duration - 0.1, 17):
        q_minus, v_minus, _ = traj.sample(t - h)
        q_plus, v_plus, _ = traj.sample(t + h)
        _, v, a = traj.sample(t)
        assert_allclose((q_plus - q_minus) / (2 * h), v, rtol=1e-6, atol=1e-7)
        assert_allclose((v_plus - v_minus) / (2 * h), a, rtol=1e-6, atol=1e-6)


def test_it_starts_and_ends_at_rest_at_its_start_pose():
    traj = series()
    for t in (1e-9, traj.period, traj.duration - 1e-9):  # and at every period
        q, v, a = traj._series(t)
        assert_allclose(q, traj.q_start, atol=1e-7)
        assert_allclose(v, 0.0, atol=1e-7)
        assert_allclose(a, 0.0, atol=1e-6)
    assert_allclose(FourierExcitation.from_dict(traj.as_dict()).sample(1.234),
                    traj.sample(1.234))


def test_the_optimised_excitation_is_within_the_margin_and_better_conditioned(iiwa):
    margin = 0.6
    traj, cond = optimise_excitation(iiwa, period=4.0, periods=2, harmonics=3, margin=margin,
                                     max_iterations=8)
    _, one_step = optimise_excitation(iiwa, period=4.0, harmonics=3, margin=margin,  # (SLSQP)
                                        max_iterations=1)
    assert 1.0 < cond < one_step
    lim = iiwa.limits
    middle, half = 0.5 * (lim.lower + lim.upper), 0.5 * (lim.upper - lim.lower)
    times = np.linspace(0.0, traj.duration, 4001)
    q, v, a = (np.array(x) for x in zip(*(traj.sample(t) for t in times)))
    tau = np.array([iiwa.inverse_dynamics(*x) for x in zip(q, v, a)])
    assert np.all(np.abs(q - middle) <= margin * half + 1e-12)
    assert np.all(np.abs(v) <= margin * lim.velocity + 1e-12)
    assert np.all(np.abs(tau) <= margin * lim.effort + 1e-9)
    assert_allclose(traj.sample(0.0)[1:], 0.0, atol=1e-12)
    assert_allclose(traj.sample(traj.duration)[1:], 0.0, atol=1e-12)
    assert np.max(np.abs(v)) > 0.05 * np.max(lim.velocity)  # it moves


@pytest.mark.parametrize("change, message", [
    (dict(a=np.ones((3, 4))), "not at rest at t = 0"),
    (dict(a=np.ones((2, 4))), r"must be \(3, harmonics\) arrays"),
    (dict(period=0.0), "period must be > 0 s"),
    (dict(periods=1.5), "periods must be an integer >= 1"),
])
def test_a_bad_series_is_refused(change, message):
    good = series().as_dict()
    kwargs = dict(q_start=good["q_start"], a=good["a"], b=good["b"], period=5.0, periods=1)
    kwargs.update(change)
    with pytest.raises(TorqueControlError, match=message):
        FourierExcitation(**kwargs)


@pytest.mark.parametrize("document, message", [
    ({"type": "sinusoid"}, "expected a mapping with type: fourier_excitation"),
    ({"type": "fourier_excitation", "period": 1.0}, "missing q_start, a, b"),
])
def test_a_bad_excitation_file_is_refused(document, message):
    with pytest.raises(TorqueControlError, match=message):
        FourierExcitation.from_dict(document)


@pytest.mark.parametrize("kwargs, message", [
    (dict(harmonics=1), r"harmonics must be an integer in \[2, 20\]"),
    (dict(margin=1.5), r"margin must be in \(0, 1\]"),
    (dict(q_start=np.full(7, 3.0)), "start pose is outside the margin"),
])
def test_optimise_refuses_bad_settings(iiwa, kwargs, message):
    with pytest.raises(TorqueControlError, match=message):
        optimise_excitation(iiwa, **kwargs)
