"""Log-Cholesky coordinates of the inertial parameters (docs/math.md section 9): every theta is
a physically consistent body, the chain-rule step is d pi / d theta inverted, and the adaptive
laws built on it keep the theory's identities."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose

from torque_control import inertia_param
from torque_control.laws import make_law
from torque_control.model import RobotModel

thetas = arrays(np.float64, (3, 10), elements=st.floats(-4.0, 4.0))
# Round trips through pi lose J > 0 where J is near singular in floating point (cond ~1e16):
# those go through moderate coordinates.
moderate = arrays(np.float64, (3, 10), elements=st.floats(-1.5, 1.5))


def central_moments(bodies):
    """Principal moments about the centre of mass, from the definition (not the module)."""
    out = []
    for m, h, i in zip(bodies[:, 0], bodies[:, 1:4], bodies[:, 4:]):
        inertia = np.array([[i[0], i[1], i[3]], [i[1], i[2], i[4]], [i[3], i[4], i[5]]])
        c = h / m
        out.append(np.linalg.eigvalsh(inertia - m * (c @ c * np.eye(3) - np.outer(c, c))))
    return np.array(out)


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


@settings(max_examples=200, deadline=None)
@given(theta=thetas)
def test_every_theta_is_a_physically_consistent_body(theta):
    bodies = inertia_param.parameters_of_theta(theta)
    assert np.all(bodies[:, 0] > 0.0)
    moments = central_moments(bodies)
    scale = 1e-9 * (1.0 + np.abs(moments).max(axis=1, keepdims=True))
    assert np.all(moments >= -scale)
    a, b, c = moments.T  # triangle inequalities of the principal moments
    assert np.all(a + b >= c - scale[:, 0]) and np.all(a + c >= b - scale[:, 0])


@settings(max_examples=50, deadline=None)
@given(theta=moderate)
def test_theta_and_pi_round_trip(theta):
    bodies = inertia_param.parameters_of_theta(theta)
    back = inertia_param.theta_of_factor(inertia_param.factor(bodies))
    assert_allclose(inertia_param.parameters_of_theta(back), bodies, rtol=1e-9,
                    atol=1e-12 * np.abs(bodies).max())


def test_an_inconsistent_body_has_no_factor():
    bad = np.array([[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 3.0]])  # Izz > Ixx + Iyy
    with pytest.raises(np.linalg.LinAlgError):
        inertia_param.factor(bad)


@settings(max_examples=30, deadline=None)
@given(theta=moderate, seed=st.integers(0, 2**31 - 1))
def test_the_jacobian_matches_finite_differences(theta, seed):
    direction = np.random.default_rng(seed).standard_normal(theta.shape)
    h = 1e-6
    numeric = (inertia_param.parameters_of_theta(theta + h * direction)
               - inertia_param.parameters_of_theta(theta - h * direction)) / (2 * h)
    analytic = np.einsum("bij,bj->bi", inertia_param.jacobian(theta), direction)
    assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6 * (1 + np.abs(numeric).max()))


@settings(max_examples=30, deadline=None)
@given(theta=moderate, seed=st.integers(0, 2**31 - 1))
def test_the_step_is_the_chain_rule_with_the_inverted_jacobian(theta, seed):
    """inertia_param.step (no Jacobian formed) == theta + (d pi/d theta)^-1 d_pi, and its pi
    is pi + d_pi to first order."""
    L = inertia_param.factor_of_theta(theta)
    bodies = inertia_param.parameters_of_theta(theta)
    d_pi = 1e-7 * np.random.default_rng(seed).standard_normal(theta.shape) * (
        1.0 + np.abs(bodies))
    stepped = inertia_param.step(L, np.linalg.inv(L), d_pi)
    d_theta = np.linalg.solve(inertia_param.jacobian(theta), d_pi[..., None])[..., 0]
    assert_allclose(inertia_param.theta_of_factor(stepped), theta + d_theta, rtol=1e-7,
                    atol=1e-9)

    def remainder(scale):  # pi(step) - pi - d_pi: second order in the step
        L_new = inertia_param.step(L, np.linalg.inv(L), scale * d_pi)
        new = inertia_param.parameters(L_new @ np.swapaxes(L_new, 1, 2))
        return np.abs(new - bodies - scale * d_pi).max()

    big, small = remainder(1e3), remainder(1e2)
    assert small <= 0.02 * big + 1e-14 * (1 + np.abs(bodies).max())  # ~1/100 for 1/10


def test_a_huge_step_stays_consistent():
    theta = np.zeros((2, 10))
    L = inertia_param.factor_of_theta(theta)
    d_pi = np.full((2, 10), -50.0)  # would make the mass -49 as a plain Euler step
    stepped = inertia_param.step(L, np.linalg.inv(L), d_pi)
    bodies = inertia_param.parameters(stepped @ np.swapaxes(stepped, 1, 2))
    inertia_param.factor(bodies)  # no LinAlgError
    assert np.all(bodies[:, 0] > 0.0)


@pytest.mark.parametrize("law", ["adaptive_inverse_dynamics", "passivity_adaptive"])
def test_with_the_exact_model_the_estimate_stays_and_tracking_is_exact(model, law):
    """pi^ = pi, states on the reference that move as the commanded torque makes them
    (v_k+1 = v_k + dt a_d,k, what PyBullet's semi-implicit Euler does): the tracking error
    and the prediction error are 0, so pi^ does not move, and tau = M a_d + C v + g gives
    a == a_d (computed-torque identity) with the estimate."""
    rng = np.random.default_rng(3)
    ctl = make_law(law, model)
    dt = 1e-3
    q, v = model.neutral() + 0.3 * rng.standard_normal(model.n), rng.standard_normal(model.n)
    for k in range(50):
        a_d = rng.standard_normal(model.n)
        tau = ctl.compute(k * dt, q, v, q, v, a_d)
        assert_allclose(tau, model.inverse_dynamics(q, v, a_d), rtol=1e-9, atol=1e-9)
        a = np.linalg.solve(model.mass_matrix(q), tau - model.inverse_dynamics(q, v, 0 * v))
        assert_allclose(a, a_d, rtol=1e-7, atol=1e-7)
        v = v + dt * a_d
        q = q + dt * v
    assert_allclose(ctl.pi_hat, model.pi, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("law", ["adaptive_inverse_dynamics"])
def test_a_long_random_drive_never_leaves_the_consistent_set(model, law):
    """Large rates for 2000 steps: every estimate passes the certificate and is in the box
    (passivity_adaptive's estimate is box-only)."""
    rng = np.random.default_rng(11)
    ctl = make_law(law, model)
    est = ctl.estimate
    for k in range(2000):
        q = model.neutral() + 0.5 * rng.standard_normal(model.n)
        ctl.compute(k * 1e-3, q, 3 * rng.standard_normal(model.n), q + rng.standard_normal(model.n),
                    3 * rng.standard_normal(model.n), 10 * rng.standard_normal(model.n))
        est.rate *= 1e3  # far beyond the designed rates
    assert est.certified(est.pi_hat)
    inertia_param.factor(est.pi_hat.reshape(-1, 10))
    assert np.all(est.pi_hat >= est.lower) and np.all(est.pi_hat <= est.upper)
    assert not np.allclose(est.pi_hat, model.pi)
