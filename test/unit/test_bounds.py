"""Sampled uncertainty bounds, the parameter box and the Lyapunov matrix P."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control import bounds
from torque_control.errors import GainError
from torque_control.laws.robust_inverse_dynamics import RobustInverseDynamicsGains
from torque_control.lyapunov import error_dynamics, lyapunov_matrix
from torque_control.model import RobotModel


@pytest.fixture(scope="module")
def iiwa():
    return RobotModel.from_urdf("iiwa")


def test_alpha_below_one_for_inertia_and_light_payload_ranges(iiwa):
    truths = bounds.uncertainty_models(iiwa, (0.0, 0.1), (0.0, 0.0, 0.0), (0.9, 1.1))
    assert len(truths) == 4
    b = bounds.inverse_dynamics_bounds(iiwa, truths, samples=200, velocity_limit=2.0)
    assert 0.11 < b.alpha < 1.0  # 1/0.9 - 1 from the scale alone
    assert 0.0 < b.M_m < b.M_M and b.Phi > 0.0
    assert b.rho(10.0) == pytest.approx((b.alpha * 10.0 + b.M_M * b.Phi) / (1 - b.alpha))


@pytest.mark.parametrize("payload,scale", [((0.0, 3.0), (1.0, 1.0)), ((0.0, 50.0), (0.2, 5.0))])
def test_alpha_at_least_one_picks_M_hat_from_the_bounds_of_M_inverse(iiwa, payload, scale):
    # 3 kg at 5 cm from the flange already gives ||M^-1 M^ - I|| ~ 7 on the iiwa with the
    # nominal M^ (the spectral radius is < 1, the norm the bound needs is not): the design
    # takes M^ = 2/(M_M + M_m) I instead, whose alpha = (M_M - M_m)/(M_M + M_m) < 1.
    g = RobustInverseDynamicsGains.from_uncertainty(iiwa, 10.0, payload, (0.0, 0.0, 0.05),
                                                    scale, samples=100)
    truths = bounds.uncertainty_models(iiwa, payload, (0.0, 0.0, 0.05), scale)
    b = bounds.inverse_dynamics_bounds(iiwa, truths, samples=100)
    assert b.alpha_nominal >= 1.0 and b.mass_model == g.mass_model == "scaled_identity"
    assert g.alpha == b.alpha == pytest.approx((b.M_M - b.M_m) / (b.M_M + b.M_m))
    assert g.alpha < 1.0
    assert g.mass_scale == pytest.approx(2.0 / (b.M_M + b.M_m))
    assert "alpha = " in b.describe() and "I = 2/(M_M + M_m) I" in b.describe()
    qs, _ = bounds.sample_joint_space(iiwa, 100)  # the same samples
    worst = max(np.linalg.norm(g.mass_scale * np.linalg.inv(t.mass_matrix(q)) - np.eye(7), 2)
                for q in qs for t in truths)
    assert worst <= g.alpha + 1e-12


def test_no_M_hat_is_refused_with_the_reason(iiwa, monkeypatch):
    """Only an M^-1 not bounded away from 0 (a singular M somewhere) defeats every M^."""
    truth = iiwa.with_payload(3.0, (0.0, 0.0, 0.05))
    monkeypatch.setattr(truth, "mass_matrix", lambda q: np.diag([1e300] + [1.0] * 6))
    with pytest.raises(GainError, match=r"^alpha: no M\^ gives .* not bounded away from 0"):
        bounds.inverse_dynamics_bounds(iiwa, [truth], samples=5)


def test_scaled_identity_choice_of_the_text(iiwa):
    """M^ = 2/(M_M + M_m) I gives ||M^-1 M^ - I|| <= (M_M - M_m)/(M_M + M_m) < 1."""
    b = bounds.inverse_dynamics_bounds(iiwa, [iiwa], samples=100)
    qs, _ = bounds.sample_joint_space(iiwa, 100)
    M_hat = 2.0 / (b.M_M + b.M_m) * np.eye(7)
    worst = max(np.linalg.norm(np.linalg.solve(iiwa.mass_matrix(q), M_hat) - np.eye(7), 2)
                for q in qs)
    assert worst <= (b.M_M - b.M_m) / (b.M_M + b.M_m) + 1e-12 < 1.0
    assert b.alpha < 1e-9 and b.Phi < 1e-9  # the exact model has no uncertainty


@settings(max_examples=20, deadline=None)
@given(mass=st.floats(0.01, 5.0), x=st.floats(-1, 1), y=st.floats(-1, 1), z=st.floats(-1, 1),
       scale=st.floats(0.9, 1.1))
def test_parameter_box_contains_the_uncertain_models(iiwa, mass, x, y, z, scale):
    com = 0.2 * np.array([x, y, z]) / max(1.0, np.linalg.norm([x, y, z]))
    lower, upper = bounds.parameter_box(iiwa.pi, 0.1, 5.0, 0.2)
    truth = iiwa.with_inertia_scale(scale).with_payload(mass, com)
    assert np.all(truth.pi >= lower - 1e-12) and np.all(truth.pi <= upper + 1e-12)
    assert np.linalg.norm(truth.pi - iiwa.pi) <= bounds.parameter_error_bound(iiwa.pi, lower,
                                                                              upper)
    assert np.all(lower[0::10] > 0.0)


def test_reference_inertia_lies_between_the_extremes(iiwa):
    ref = bounds.reference_inertia(iiwa, samples=100)
    qs, _ = bounds.sample_joint_space(iiwa, 100)
    diag = np.array([np.diag(iiwa.mass_matrix(q)) for q in qs])
    assert np.all(diag.min(0) <= ref + 1e-12) and np.all(ref <= diag.max(0) + 1e-12)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_P_solves_the_lyapunov_equation(seed):
    rng = np.random.default_rng(seed)
    kp, kv = rng.uniform(1, 1000, 7), rng.uniform(1, 100, 7)
    A, B = error_dynamics(kp, kv)
    P = lyapunov_matrix(kp, kv)
    assert_allclose(A.T @ P + P @ A, -np.eye(14), atol=1e-9 * max(1.0, np.abs(P).max()))
    assert np.linalg.eigvalsh(P)[0] > 0.0 and B.shape == (14, 7)
    assert_allclose(P, P.T)
