"""Friction in the laws (issue 23 item 1): every law adds the model's tau_f^(v); with the exact
model and friction the computed-torque loop gives a == y; the robust bounds grow by the stated
friction error; the adaptive laws' friction estimate stays >= 0 and learns the friction; the
settings refuse implausible friction; a live change acts from the next step."""

import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose

from torque_control.controller import Controller
from torque_control.design import default_gains
from torque_control.design_basis import Uncertainty
from torque_control.errors import TorqueControlError
from torque_control.friction import JointFriction
from torque_control.laws import law_names, make_law
from torque_control.laws._friction_estimate import FrictionEstimate
from torque_control.model import RobotModel
from torque_control.robots import resolve_robot
from torque_control.trajectories import hold

MODEL = RobotModel.from_urdf(resolve_robot("iiwa")[0])
N = MODEL.n
RNG = np.random.default_rng(3)
FRICTION = JointFriction(N, RNG.uniform(0.1, 2.0, N), RNG.uniform(0.1, 3.0, N), 0.05)
ADAPTIVE = ("adaptive_inverse_dynamics", "passivity_adaptive")


def _state(rng):
    q = rng.uniform(MODEL.limits.lower, MODEL.limits.upper) * 0.8
    v = rng.uniform(-1.0, 1.0, N)
    q_d = q + rng.uniform(-0.05, 0.05, N)
    return q, v, q_d, v + rng.uniform(-0.1, 0.1, N), rng.uniform(-2.0, 2.0, N)


@pytest.mark.parametrize("law", law_names())
def test_every_law_adds_the_model_friction_torque(law):
    """Fresh laws, the same first step: the difference is tau_f^(v) exactly (the adaptive laws'
    estimate starts at the model's friction)."""
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, v, q_d, v_d, a_d = _state(rng)
        without = make_law(law, MODEL).compute(0.0, q, v, q_d, v_d, a_d)
        with_friction = make_law(law, MODEL, friction=FRICTION).compute(0.0, q, v, q_d, v_d, a_d)
        assert_allclose(with_friction - without, FRICTION.torque(v), rtol=1e-9, atol=1e-9)


def test_exact_model_with_friction_gives_the_commanded_acceleration():
    """tau = M y + C v + g + tau_f(v) on the plant M a + C v + g + tau_f(v) = tau: a == y."""
    law = make_law("computed_torque", MODEL, friction=FRICTION)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, v, q_d, v_d, a_d = _state(rng)
        tau = law.compute(0.0, q, v, q_d, v_d, a_d)
        a = pin.aba(MODEL.model, MODEL.data, q, v, tau - FRICTION.torque(v))
        e, ed = q_d - q, v_d - v
        y = a_d + law.kv * ed + law.kp * e
        assert_allclose(a, y, rtol=1e-7, atol=1e-7)


def test_friction_regressor_times_theta_is_the_friction_torque():
    v = np.random.default_rng(2).uniform(-2.0, 2.0, N)
    assert_allclose(FRICTION.regressor(v) @ FRICTION.theta, FRICTION.torque(v), rtol=1e-12)


def test_the_robust_bounds_take_the_stated_friction_error():
    told = Uncertainty(viscous=(0.5,), coulomb=tuple(np.full(N, 2.0)))
    for law, field in (("robust_inverse_dynamics", "rho"), ("passivity_robust", "friction_rho")):
        plain = default_gains(MODEL, law, Uncertainty())
        with_friction = default_gains(MODEL, law, told)
        assert getattr(with_friction, field) > getattr(plain, field), law
    rho_f = default_gains(MODEL, "passivity_robust", told).friction_rho
    assert_allclose(rho_f, np.linalg.norm(np.concatenate([np.full(N, 0.5), np.full(N, 2.0)])))


def test_adaptive_friction_rates_come_from_the_stated_friction_error_only():
    for law in ADAPTIVE:
        plain = default_gains(MODEL, law, Uncertainty())
        assert not np.any(plain.friction_rate_viscous) and not np.any(plain.friction_rate_coulomb)
        told = default_gains(MODEL, law, Uncertainty(viscous=(0.5,), coulomb=(2.0,)))
        assert np.all(np.asarray(told.friction_rate_coulomb) > 0.0), law
        # the rigid-body design without stated friction is the one it was
        assert plain.gamma_mass == default_gains(MODEL, law).gamma_mass


def test_the_friction_estimate_stays_nonnegative_and_starts_from_the_model():
    estimate = FrictionEstimate(N)
    estimate.configure(1e3, 1e3)
    estimate.set_friction(FRICTION)
    assert_allclose(estimate.theta, FRICTION.theta)
    v = np.full(N, 0.5)
    for _ in range(200):  # an error signal that pushes every coefficient down
        estimate.torque(v, -np.ones(N), 1e-3)
    assert np.all(estimate.theta >= 0.0) and not np.any(estimate.theta > FRICTION.theta)
    assert np.all(estimate.theta[N:] == 0.0)
    estimate.rate[:] = np.nan  # a non-finite step: back to the model's friction
    estimate.torque(v, np.zeros(N), 1e-3)
    assert_allclose(estimate.theta, FRICTION.theta)


@pytest.mark.parametrize("changes, reason", [
    ({"friction.viscous": [-1.0]}, "friction.viscous: must be >= 0.0"),
    ({"friction.coulomb": [float("nan")]}, "friction.coulomb: must be finite"),
    ({"friction.coulomb": [1e4]}, "friction.coulomb: must be <= torque_limits"),
    ({"friction.smoothing": 0.0}, "friction.smoothing: must be >= 0.0001"),
    ({"friction.viscous": [1.0, 2.0]}, "friction.viscous: expected 1 or 7 finite values"),
])
def test_implausible_friction_is_refused_with_the_reason(changes, reason):
    controller = Controller(MODEL, {"torque_limits": MODEL.limits.effort.tolist()})
    with pytest.raises(TorqueControlError, match=reason.replace("(", r"\(")):
        controller.validate(changes)


def test_a_live_friction_change_acts_from_the_next_step():
    values = {"torque_limits": (10.0 * MODEL.limits.effort).tolist(),
              "controller_type": "computed_torque"}
    q = 0.5 * (MODEL.limits.lower + MODEL.limits.upper)
    v = np.full(N, 0.3)
    controllers = [Controller(MODEL, values) for _ in range(2)]
    for c in controllers:
        c.set_trajectory(hold(q, 10.0).to_points(1e-3), 0)
    changed = {"friction.viscous": FRICTION.viscous.tolist(),
               "friction.coulomb": FRICTION.coulomb.tolist()}
    taus = [[], []]
    for k in range(1, 4):
        if k == 2:
            controllers[1].apply(changed)
        for c, out in zip(controllers, taus):
            out.append(c.compute(k * 1_000_000, q, v))
    assert_allclose(taus[1][0], taus[0][0], rtol=0, atol=0)
    assert_allclose(taus[1][1] - taus[0][1], FRICTION.torque(v), rtol=1e-9, atol=1e-9)
