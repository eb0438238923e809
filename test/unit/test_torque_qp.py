"""Torque QP: primal (OSQP) and dual (Hildreth) agree, respect the limits, count events."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.torque_qp import TorqueQP

WEIGHTINGS = ("identity", "diagonal", "mass_inverse")


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


@pytest.fixture(scope="module")
def solvers(model):
    """A (primal, dual) pair per weighting; limits are re-set per example."""
    weights = np.random.default_rng(0).uniform(0.1, 10.0, 7)
    return {w: tuple(TorqueQP(model, w, s, weights=weights) for s in ("primal", "dual"))
            for w in WEIGHTINGS}


def problem(model, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.limits.lower, model.limits.upper)
    tau_max = rng.uniform(1.0, 100.0, 7)
    tau_min = -rng.uniform(1.0, 100.0, 7)
    return q, rng.normal(0.0, 100.0, 7), tau_min, tau_max


def with_limits(qp, tau_min, tau_max):
    qp.set_limits(tau_min, tau_max)
    return qp


def kkt_residual(qp, q, tau_0, tau):
    """max violation of: grad = Pi (tau - tau_0) is 0 on free joints, <= 0 at tau_max, >= 0
    at tau_min (independent of either solver)."""
    grad = qp.weight(q) @ (tau - tau_0)
    tol = 1e-7 * 200
    up, low = tau >= qp.tau_max - tol, tau <= qp.tau_min + tol
    free = ~(up | low)
    return max(np.abs(grad[free]).max(initial=0.0), grad[up].max(initial=0.0),
               (-grad[low]).max(initial=0.0))


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_primal_and_dual_agree_and_respect_the_limits(model, solvers, weighting, seed):
    q, tau_0, tau_min, tau_max = problem(model, seed)
    primal, dual = (with_limits(s, tau_min, tau_max) for s in solvers[weighting])
    tau_p, tau_d = primal.solve(q, tau_0), dual.solve(q, tau_0)
    assert_allclose(tau_p, tau_d, atol=1e-6, rtol=0)
    for tau in (tau_p, tau_d):
        assert np.all(tau <= tau_max) and np.all(tau >= tau_min)
    assert kkt_residual(dual, q, tau_0, tau_d) < 1e-6 * (1 + np.abs(dual.weight(q)).max())
    assert primal.fallbacks == dual.fallbacks == 0
    assert primal.active_limits == dual.active_limits


# Found by the test above (its solvers are shared, so each example is warm started by the one
# before): after the first problem, Hildreth from the stale lambda did not converge on the
# second in 200 sweeps (W = M(q), condition ~4000) and the dual fell back to clipping, e.g.
# joint 4 at 24.21 (primal) vs -45.86 (dual) for (1297422015, 1271612440).
@pytest.mark.parametrize("seeds", [(626647812, 3554618841), (1752177150, 1525463802),
                                   (1620690762, 2111429532), (1297422015, 1271612440)])
def test_dual_mass_inverse_converges_from_a_stale_warm_start(model, seeds):
    primal, dual = (TorqueQP(model, "mass_inverse", s) for s in ("primal", "dual"))
    for seed in seeds:
        q, tau_0, tau_min, tau_max = problem(model, seed)
        tau_p = with_limits(primal, tau_min, tau_max).solve(q, tau_0)
        tau_d = with_limits(dual, tau_min, tau_max).solve(q, tau_0)
    assert primal.fallbacks == dual.fallbacks == 0
    assert_allclose(tau_d, tau_p, atol=1e-6, rtol=0)


def test_dual_converges_where_the_active_set_guesses_cycle(model):
    """Ill-conditioned W that are no M-matrices (condition up to 1e6): the primal-dual
    active-set iteration cycles on some; the monotone active-set method must finish them."""
    rng = np.random.default_rng(1)
    dual = TorqueQP(model, "mass_inverse", "dual")
    for _ in range(300):
        Q = np.linalg.qr(rng.normal(size=(7, 7)))[0]
        W = Q @ np.diag(np.logspace(0, rng.uniform(0, 6), 7)) @ Q.T
        dual.inverse_weight = lambda q, W=W: W
        tau_min, tau_max = -rng.uniform(1.0, 100.0, 7), rng.uniform(1.0, 100.0, 7)
        tau_0 = rng.normal(0.0, 100.0, 7)
        tau = with_limits(dual, tau_min, tau_max).solve(None, tau_0)
        assert np.all(tau <= tau_max) and np.all(tau >= tau_min)
        dual.weight = lambda q, Pi=np.linalg.inv(W): Pi  # for the KKT check
        assert kkt_residual(dual, None, tau_0, tau) < 1e-6
    assert dual.fallbacks == 0


@pytest.mark.parametrize("weighting", ("identity", "diagonal"))
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_diagonal_weighting_is_clipping(model, solvers, weighting, seed):
    """`solve` takes the closed form there; each solver run on the problem must find it."""
    q, tau_0, tau_min, tau_max = problem(model, seed)
    clipped = np.clip(tau_0, tau_min, tau_max)
    for qp in solvers[weighting]:
        with_limits(qp, tau_min, tau_max)
        assert_allclose(qp.solve(q, tau_0), clipped, atol=0)
        active = qp.active_limits
        assert active == np.count_nonzero((tau_0 > tau_max) | (tau_0 < tau_min))
        assert_allclose(qp._iterative(q, tau_0), clipped, atol=1e-7)
        assert qp.active_limits == active and qp.fallbacks == 0


def test_osqp_through_its_extension_object_equals_its_python_wrapper(model):
    """The primal calls osqp's extension object directly; the wrapper's path is the
    fallback for an osqp without one, and must give the same torques."""
    fast, wrapped = (TorqueQP(model, "mass_inverse", "primal") for _ in range(2))
    assert fast._ext is not None
    wrapped._ext = None
    for seed in range(40):
        q, tau_0, tau_min, tau_max = problem(model, seed)
        tau = with_limits(fast, tau_min, tau_max).solve(q, tau_0)
        assert_allclose(tau, with_limits(wrapped, tau_min, tau_max).solve(q, tau_0), atol=1e-9)
    assert fast.fallbacks == wrapped.fallbacks == 0


def test_mass_inverse_differs_from_clipping_and_lets_free_joints_follow(model):
    qp = TorqueQP(model, "mass_inverse", "dual", tau_min=-20.0, tau_max=20.0)
    q = np.array([0.3, 0.8, -0.2, -1.2, 0.1, 0.6, 0.0])
    tau_0 = np.array([5.0, 60.0, 1.0, -10.0, 0.5, 0.2, 0.0])
    tau = qp.solve(q, tau_0)
    assert tau[1] == pytest.approx(20.0) and qp.active_limits >= 1
    assert not np.allclose(tau, np.clip(tau_0, -20.0, 20.0))
    # The accelerations of the free joints change less than with clipping (Gauss).
    M = model.mass_matrix(q)
    da_qp = np.linalg.solve(M, tau - tau_0)
    da_clip = np.linalg.solve(M, np.clip(tau_0, -20, 20) - tau_0)
    assert da_qp @ M @ da_qp <= da_clip @ M @ da_clip


def test_inside_the_limits_tau_is_unchanged_and_counters(model):
    qp = TorqueQP(model, "mass_inverse", "primal")
    tau_0 = np.full(7, 10.0)
    assert_allclose(qp.solve(model.neutral(), tau_0), tau_0)
    assert (qp.active_limits, qp.steps_with_active_limits, qp.steps) == (0, 0, 1)
    qp.solve(model.neutral(), np.full(7, 400.0))
    assert qp.active_limits > 0 and qp.steps_with_active_limits == 1 and qp.steps == 2


def test_no_convergence_falls_back_to_clipping_and_is_counted(model):
    qp = TorqueQP(model, "mass_inverse", "dual", tau_min=-5.0, tau_max=5.0, max_iter=0)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, tau_0 = rng.uniform(-1, 1, 7), rng.normal(0, 50, 7)
        tau = qp.solve(q, tau_0)
        if qp.fallbacks:
            assert_allclose(tau, np.clip(tau_0, -5.0, 5.0))
            return
    pytest.fail("the face steps alone solved every problem: no fallback exercised")


def test_bad_arguments(model):
    with pytest.raises(TorqueControlError, match="unknown weighting"):
        TorqueQP(model, "full")
    with pytest.raises(TorqueControlError, match="unknown solver"):
        TorqueQP(model, solver="simplex")
    with pytest.raises(TorqueControlError, match="tau_min must be < tau_max"):
        TorqueQP(model, tau_min=1.0, tau_max=1.0)
