"""The seven laws against their equations (docs/math.md), on the iiwa model, no simulator."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control import design, inertia_param
from torque_control.laws import gains_class, law_names, make_law
from torque_control.lyapunov import boundary_layer, implicit_sign, lyapunov_matrix
from torque_control.model import RobotModel

seeds = st.integers(min_value=0, max_value=2**32 - 1)
DT = 1e-3


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


def sample(model, seed, scale=1.0):
    """(q, v, q_d, v_d, a_d) with errors of order `scale` x 0.1 rad."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.limits.lower, model.limits.upper)
    v = rng.uniform(-1.0, 1.0, model.n)
    return (q, v, q + scale * rng.normal(0, 0.1, model.n), v + scale * rng.normal(0, 0.3, model.n),
            rng.normal(0, 2.0, model.n))


def forward_dynamics(model, q, v, tau):
    return np.linalg.solve(model.mass_matrix(q), tau - model.inverse_dynamics(q, v, 0 * v))


@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_computed_torque_exact_model_gives_the_outer_loop_acceleration(model, seed):
    q, v, q_d, v_d, a_d = sample(model, seed)
    law = make_law("computed_torque", model)
    a = forward_dynamics(model, q, v, law.compute(0.0, q, v, q_d, v_d, a_d))
    assert_allclose(a, a_d + 40.0 * (v_d - v) + 400.0 * (q_d - q), rtol=1e-8, atol=1e-8)
    zeta = np.concatenate([q_d - q, v_d - v])
    assert_allclose(law.state()["V"], zeta @ law.P @ zeta)


@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_passivity_torque(model, seed):
    q, v, q_d, v_d, a_d = sample(model, seed)
    law = make_law("passivity", model)
    kp, kv = law.gains.vector("kp", 7), law.gains.vector("kv", 7)
    lam = kp / kv
    e, ed = q_d - q, v_d - v
    v_r, a_r, r = v_d + lam * e, a_d + lam * ed, ed + lam * e
    expected = (kp * e + kv * ed + model.mass_matrix(q) @ a_r
                + model.coriolis_matrix(q, v) @ v_r + model.gravity(q))
    assert_allclose(law.compute(0.0, q, v, q_d, v_d, a_d), expected, rtol=1e-10, atol=1e-9)
    assert_allclose(law.state()["V"], 0.5 * r @ model.mass_matrix(q) @ r + e @ (kp * e))


@settings(max_examples=15, deadline=None)
@given(seed=seeds)
def test_robust_laws_with_rho_zero_are_their_nominal_laws(model, seed):
    x = sample(model, seed)
    pairs = [("robust_inverse_dynamics", "computed_torque", dict(rho=0.0, alpha=0.0)),
             ("passivity_robust", "passivity", dict(rho=0.0))]
    for robust, nominal, zero in pairs:
        for term in ("implicit", "boundary_layer"):
            law = make_law(robust, model, make_law(robust, model).gains.replace(
                robust_term=term, **zero))
            assert_allclose(law.compute(0.0, *x), make_law(nominal, model).compute(0.0, *x),
                            rtol=1e-10, atol=1e-9)
        law = make_law(robust, model, make_law(robust, model).gains.replace(**zero))
        assert_allclose(law.compute(0.0, *x), make_law(nominal, model).compute(0.0, *x),
                        rtol=1e-10, atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(seed=seeds)
def test_adaptive_laws_at_the_nominal_estimate_are_their_known_model_laws(model, seed):
    x = sample(model, seed)
    for adaptive, known in (("adaptive_inverse_dynamics", "computed_torque"),
                            ("passivity_adaptive", "passivity")):
        assert_allclose(make_law(adaptive, model).compute(0.0, *x),
                        make_law(known, model).compute(0.0, *x), rtol=1e-10, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(seed=seeds, rho=st.floats(1e-6, 1e4), eps=st.floats(1e-3, 10.0))
def test_boundary_layer_is_continuous_at_eps(seed, rho, eps):
    w = np.random.default_rng(seed).normal(size=7)
    w *= eps / np.linalg.norm(w)
    inside, was_inside = boundary_layer(w * (1 - 1e-9), rho, eps)
    outside, was_outside = boundary_layer(w * (1 + 1e-9), rho, eps)
    assert was_inside and not was_outside
    assert_allclose(inside, outside, atol=1e-8 * (1.0 + rho))
    assert_allclose(np.linalg.norm(outside), rho, rtol=1e-12)


def test_robust_dy_follows_the_state_dependent_rho(model):
    q, v, q_d, v_d, a_d = sample(model, 3, scale=5.0)
    gains = gains_class("robust_inverse_dynamics")(rho=100.0, alpha=0.5, eps=1e-6,
                                                   robust_term="boundary_layer")
    law = make_law("robust_inverse_dynamics", model, gains)
    tau = law.compute(0.0, q, v, q_d, v_d, a_d)
    e, ed = q_d - q, v_d - v
    rho = 100.0 + 0.5 / 0.5 * np.linalg.norm(40.0 * ed + 400.0 * e)
    w = law.P[7:] @ np.concatenate([e, ed])
    dy = rho * w / np.linalg.norm(w)
    assert_allclose(tau, model.inverse_dynamics(q, v, a_d + 40 * ed + 400 * e + dy), rtol=1e-10)
    s = law.state()
    assert s["in_boundary_layer"] == 0.0
    assert_allclose((s["rho"], s["dy_norm"], s["BtPzeta_norm"]), (rho, rho, np.linalg.norm(w)))


def test_passivity_adaptive_update_direction(model):
    q, v, q_d, v_d, a_d = sample(model, 5)
    law = make_law("passivity_adaptive", model)
    law.compute(0.0, q, v, q_d, v_d, a_d)
    assert_allclose(law.pi_hat, model.pi)  # first call: dt = 0
    law.compute(DT, q, v, q_d, v_d, a_d)
    lam = law.gains.vector("kp", 7) / law.gains.vector("kv", 7)
    e, ed = q_d - q, v_d - v
    Y = model.slotine_li_regressor(q, v, v_d + lam * e, a_d + lam * ed)
    expected = model.pi + DT * law.estimate.gamma_inv * (Y.T @ (ed + lam * e))
    expected = np.clip(expected, law.estimate.lower, law.estimate.upper)
    assert_allclose(law.pi_hat, expected, rtol=1e-12, atol=1e-15)
    assert not np.allclose(law.pi_hat, model.pi)


def test_adaptive_inverse_dynamics_update_direction(model):
    q, v, q_d, v_d, a_d = sample(model, 6)
    law = make_law("adaptive_inverse_dynamics", model)
    law.compute(0.0, q, v, q_d, v_d, a_d)
    v1 = v + 0.01
    law.compute(DT, q, v1, q_d, v_d, a_d)
    e, ed = q_d - q, v_d - v
    w = lyapunov_matrix(np.full(7, 400.0), np.full(7, 40.0))[7:] @ np.concatenate([e, ed])
    Phi = np.linalg.solve(model.mass_matrix(q), model.regressor(q, v, 0 * v))  # a = 0 at first
    expected = model.pi + DT * law.estimate.gamma_inv * (Phi.T @ w)
    assert_allclose(law.pi_hat, np.clip(expected, law.estimate.lower, law.estimate.upper),
                    rtol=1e-10, atol=1e-15)
    k = DT * 100.0 / (1 + DT * 100.0)  # low-pass of the differentiated v, cutoff 100 rad/s
    assert_allclose(law._a, k * (v1 - v) / DT)


@settings(max_examples=10, deadline=None)
@given(seed=seeds)
def test_estimates_stay_in_the_projection_box(model, seed):
    for name in ("adaptive_inverse_dynamics", "passivity_adaptive"):
        gains = gains_class(name)(gamma_mass=1e-6, gamma_first_moment=1e-6, gamma_inertia=1e-6)
        law = make_law(name, model, gains)
        for k in range(20):
            law.compute(k * DT, *sample(model, seed + k, scale=10.0))
            pi_hat = law.state()["pi_hat"]
            assert np.all(pi_hat >= law.estimate.lower) and np.all(pi_hat <= law.estimate.upper)
        masses = pi_hat[0::10]
        assert np.all(masses >= 0.9 * model.pi[0::10] - 1e-12)
        assert np.all(masses <= 1.1 * model.pi[0::10] + np.r_[np.zeros(6), 5.0] + 1e-12)
        assert not np.allclose(pi_hat, model.pi)


def test_adaptive_inverse_dynamics_falls_back_to_the_nominal_mass_matrix(model):
    q, v, q_d, v_d, a_d = sample(model, 8)
    law = make_law("adaptive_inverse_dynamics", model, design.default_gains(
        model, "adaptive_inverse_dynamics", design.Uncertainty(payload_mass=(0.0, 5.0))))
    # pi^ is kept consistent, so M^ is positive definite: the guard's other half, the
    # condition bound, is what can act (here set below cond(M^)).
    law.set_gains(law.gains.replace(max_condition=2.0))
    tau = law.compute(0.0, q, v, q_d, v_d, a_d)
    assert law.state()["mass_fallback"] == 1.0
    est = model.copy()
    est.set_parameters(law.pi_hat)
    y = a_d + 40 * (v_d - v) + 400 * (q_d - q)
    assert_allclose(tau, model.mass_matrix(q) @ y + est.inverse_dynamics(q, v, 0 * v), rtol=1e-10)


def test_pi_hat_setter_projects_and_set_gains_keeps_the_estimate(model):
    law = make_law("passivity_adaptive", model)  # box only
    law.pi_hat = model.pi + 100.0
    assert_allclose(law.pi_hat, law.estimate.upper)
    law.set_gains(law.gains.replace(gamma_mass=2.0))
    assert_allclose(law.pi_hat, law.estimate.upper)
    consistent = make_law("adaptive_inverse_dynamics", model)
    consistent.pi_hat = model.pi + 100.0
    seeded = consistent.pi_hat.copy()
    assert np.all(seeded >= consistent.estimate.lower)
    assert np.all(seeded <= consistent.estimate.upper)
    assert consistent.estimate.certified(seeded)
    masses_and_moments = np.r_[[0, 1, 2, 3]][None] + 10 * np.arange(7)[:, None]
    assert_allclose(seeded[masses_and_moments],  # the repair only raises inertia
                    consistent.estimate.upper[masses_and_moments])
    law.reset()
    assert_allclose(law.pi_hat, model.pi)


@pytest.mark.parametrize("name", law_names())
def test_state_reports_a_lyapunov_value(model, name):
    law = make_law(name, model)
    law.compute(0.0, *sample(model, 1))
    s = law.state()
    assert np.isfinite(s["V"]) and s["V"] > 0.0


@settings(max_examples=50, deadline=None)
@given(seed=seeds, rho=st.floats(1e-3, 1e3), scale=st.floats(1e-3, 1e3))
def test_implicit_sign_solves_the_backward_euler_inclusion(seed, rho, scale):
    """x in rho Sgn(w_pred - G x): on the surface (w+ = 0) inside the ball, else ||x|| = rho
    and x parallel to w+; x minimizes 1/2 x^T G x - w^T x over the ball; the same x from
    the problem in G's eigen-coordinates."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(5, 5))
    G = A @ A.T + 0.1 * np.eye(5)
    s2, V = np.linalg.eigh(G)
    w = scale * rng.normal(size=5)
    x, on_surface = implicit_sign(w, s2, V, rho)
    # the same problem in G's eigen-coordinates (V None: passivity_robust's call)
    x_eig, on_surface_eig = implicit_sign(V.T @ w, s2, None, rho)
    assert on_surface_eig == on_surface
    assert_allclose(V @ x_eig, x, atol=1e-12 * (1 + rho))
    w_next = w - G @ x
    assert np.linalg.norm(x) <= rho * (1 + 1e-9)
    if on_surface:
        assert_allclose(w_next, 0.0, atol=1e-9 * (1 + np.linalg.norm(w)))
    else:
        assert_allclose(np.linalg.norm(x), rho, rtol=1e-9)
        assert_allclose(x / rho, w_next / np.linalg.norm(w_next), atol=1e-7)

    def objective(y):
        return 0.5 * y @ G @ y - w @ y

    others = rng.normal(size=(200, 5))
    others *= rho * rng.uniform(0, 1, (200, 1)) ** 0.2 / np.linalg.norm(others, axis=1)[:, None]
    assert objective(x) <= min(objective(y) for y in others) + 1e-9 * (1 + abs(objective(x)))


def test_implicit_robust_inverse_dynamics_is_the_equivalent_control_on_the_surface(model):
    """Inside the ball dy = G^-1 w_pred: the next step's predicted w is 0."""
    q, v, q_d, v_d, a_d = sample(model, 11)
    gains = make_law("robust_inverse_dynamics", model).gains.replace(rho=1e6, alpha=0.1)
    law = make_law("robust_inverse_dynamics", model, gains)
    tau = law.compute(0.0, q, v, q_d, v_d, a_d)
    assert law.state()["in_boundary_layer"] == 1.0
    zeta = np.concatenate([q_d - q, v_d - v])
    dt, P = gains.period, law.P
    a = forward_dynamics(model, q, v, tau)  # the exact model: the realized acceleration
    zeta_next = zeta + dt * np.concatenate([v_d - v, a_d - a])
    assert_allclose(P[7:] @ zeta_next, 0.0, atol=1e-9 * np.linalg.norm(P[7:] @ zeta))


def test_implicit_passivity_robust_inside_is_M_r_over_dt(model):
    """On the surface Y dpi = M r_pred / dt, r_pred = r - dt M^-1 Kv r: deadbeat on r."""
    q, v, q_d, v_d, a_d = sample(model, 12)
    law = make_law("passivity_robust", model, make_law("passivity_robust", model).gains
                   .replace(rho=1e6))
    tau = law.compute(0.0, q, v, q_d, v_d, a_d)
    assert law.state()["in_boundary_layer"] == 1.0
    kp, kv = law.gains.vector("kp", 7), law.gains.vector("kv", 7)
    lam, e, ed = kp / kv, q_d - q, v_d - v
    r, M, dt = ed + lam * e, model.mass_matrix(q), law.gains.period
    r_pred = r - dt * np.linalg.solve(M, kv * r)
    nominal = make_law("passivity", model).compute(0.0, q, v, q_d, v_d, a_d)
    assert_allclose(tau - nominal, M @ r_pred / dt, rtol=1e-8, atol=1e-8)


def test_a_step_past_the_consistent_set_is_repaired_by_raising_the_inertia(model):
    """The last body's Izz pushed past the triangle inequality in one step (inside its box,
    which allows a payload's inertia): the plain step is refused by the certificate and the
    body's Sigma_c raised to the floor (m, h and the other bodies as the plain step)."""
    gains = design.default_gains(model, "adaptive_inverse_dynamics",
                                 design.Uncertainty(payload_mass=(0.0, 3.0)))
    est = make_law("adaptive_inverse_dynamics", model, gains).estimate
    step = np.zeros_like(model.pi)
    step[-1] = 1.5e-3  # Izz: I_c,zz = 2.5e-3 > I_c,xx + I_c,yy = 2e-3 kg m^2
    step[:10] = 1e-4 * model.pi[:10]
    plain = np.clip(model.pi + step, est.lower, est.upper)
    assert not est.certified(plain)  # the precondition
    est.rate[:] = step / DT
    est.advance(0.0)
    est.advance(DT)
    assert est.repairs == 1 and est.certified(est.pi_hat)
    assert_allclose(est.pi_hat[:-10], plain[:-10], rtol=0, atol=0)
    assert_allclose(est.pi_hat[-10:-6], plain[-10:-6], rtol=0, atol=0)  # m, h kept
    body = est.pi_hat[-10:]
    J = inertia_param.pseudo_inertia(body[None])[0]
    central = J[:3, :3] - np.outer(body[1:4], body[1:4]) / body[0]
    assert np.linalg.eigvalsh(central)[0] == pytest.approx(1.001 * est.floor[-1], rel=1e-6)
    assert np.all(body[[4, 6, 9]] >= plain[-10:][[4, 6, 9]] - 1e-15)  # inertia raised
