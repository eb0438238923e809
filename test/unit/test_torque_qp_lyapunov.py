"""The torque QP's lyapunov metric (docs/math.md section 7), checked by theory:
- each law's g = dV_dot/dtau is M^-1 dV/dv of its own V (the applied torque enters V_dot
  only through a = M^-1 (tau - C v - g));
- primal (OSQP) == dual; a feasible tau_0 comes back unchanged; the result is in the box;
- the V_dot it gives up is bounded by what clipping and mass_inverse give up (the bound that
  follows from optimality against any feasible torque);
- `default` resolves per law, and a bad weighting is refused in one line."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control import torque_qp
from torque_control.controller import Controller
from torque_control.validated_settings import controller_settings
from torque_control.errors import TorqueControlError
from torque_control.laws import law_class, law_names, make_law
from torque_control.model import RobotModel
from torque_control.torque_qp import LYAPUNOV_WEIGHT, METRICS, TorqueQP, resolve_weighting
from torque_control.trajectories import standard_sinusoid


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


class Gradient:
    """A gradient source the tests set per example."""

    def __init__(self, n):
        self.g = np.zeros(n)

    def __call__(self):
        return self.g


@pytest.fixture(scope="module")
def solvers(model):
    gradient = Gradient(model.n)
    return gradient, {s: TorqueQP(model, "lyapunov", s, gradient=gradient)
                      for s in ("primal", "dual")}


def problem(model, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.limits.lower, model.limits.upper)
    tau_max = rng.uniform(1.0, 100.0, model.n)
    tau_min = -rng.uniform(1.0, 100.0, model.n)
    return q, rng.normal(0.0, 100.0, model.n), tau_min, tau_max, rng.normal(0.0, 1.0, model.n)


def solve(qp, q, tau_0, tau_min, tau_max):
    qp.set_limits(tau_min, tau_max)
    return qp.solve(q, tau_0)


def law_at_random_state(model, name, seed):
    rng = np.random.default_rng(seed)
    law = make_law(name, model)
    q = rng.uniform(model.limits.lower, model.limits.upper)
    v, q_d, v_d, a_d = (rng.normal(0.0, s, model.n) for s in (0.5, 0.3, 0.5, 1.0))
    state = (q, v, q + q_d, v_d, a_d)
    law.compute(0.0, *state)
    return law, state


@pytest.mark.parametrize("name", law_names())
def test_each_laws_gradient_is_the_inverse_mass_times_dV_dv(model, name):
    """V is quadratic in v for every law, so central differences are exact up to roundoff."""
    for seed in range(3):
        law, (q, v, q_d, v_d, a_d) = law_at_random_state(model, name, seed)
        g = law.lyapunov_torque_gradient()
        saved, h = law.get_state(), 1e-4
        dV_dv = np.zeros(model.n)
        for j in range(model.n):
            values = []
            for sign in (1.0, -1.0):
                law.set_state(saved)
                law.compute(0.0, q, v + sign * h * np.eye(model.n)[j], q_d, v_d, a_d)
                values.append(law.lyapunov())
            dV_dv[j] = (values[0] - values[1]) / (2 * h)
        expected = np.linalg.solve(model.mass_matrix(q), dV_dv)
        assert_allclose(g, expected, rtol=1e-6, atol=1e-8 * np.abs(expected).max())


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_primal_and_dual_agree_within_the_box(model, solvers, seed):
    gradient, qps = solvers
    q, tau_0, tau_min, tau_max, gradient.g = problem(model, seed)
    tau_p, tau_d = (solve(qps[s], q, tau_0, tau_min, tau_max) for s in ("primal", "dual"))
    assert_allclose(tau_p, tau_d, atol=1e-6 * (1.0 + np.abs(tau_0).max()), rtol=0)
    for tau in (tau_p, tau_d):
        assert np.all(tau <= tau_max) and np.all(tau >= tau_min)
    assert qps["primal"].fallbacks == qps["dual"].fallbacks == 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_feasible_torque_is_returned_unchanged(model, solvers, seed):
    gradient, qps = solvers
    q, _, tau_min, tau_max, gradient.g = problem(model, seed)
    tau_0 = np.random.default_rng(seed).uniform(tau_min, tau_max)
    for qp in qps.values():
        tau = solve(qp, q, tau_0, tau_min, tau_max)
        assert np.array_equal(tau, tau_0) and qp.active_limits == 0


@pytest.mark.parametrize("solver", ("primal", "dual"))
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_it_gives_up_no_more_V_dot_than_clipping_and_mass_inverse_allow(model, solvers,
                                                                        solver, seed):
    """With d = tau - tau_0, R = M^-1, s = g^T M g, the minimiser d* against any feasible d:
    (g^T d*)^2 <= (g^T d)^2 + (s/k) (d^T R d - d*^T R d*). Against mass_inverse's d the
    bracket is <= 0, so |V_dot change| <= mass_inverse's; against clipping's the slack
    is at most 1/k of the change that d could make in the R metric (Cauchy-Schwarz)."""
    gradient, qps = solvers
    q, tau_0, tau_min, tau_max, g = problem(model, seed)
    gradient.g = g
    tau = solve(qps[solver], q, tau_0, tau_min, tau_max)
    mass_inverse = TorqueQP(model, "mass_inverse", "dual", tau_min, tau_max).solve(q, tau_0)
    clipped = np.clip(tau_0, tau_min, tau_max)
    M = model.mass_matrix(q)
    s = g @ M @ g

    def R(d):
        return d @ np.linalg.solve(M, d)

    d = tau - tau_0
    scale = (g @ (clipped - tau_0)) ** 2 + s * R(clipped - tau_0)
    for other in (mass_inverse, clipped):
        d_other = other - tau_0
        bound = (g @ d_other) ** 2 + s / LYAPUNOV_WEIGHT * (R(d_other) - R(d))
        assert (g @ d) ** 2 <= bound + 1e-6 * scale
    assert abs(g @ d) <= abs(g @ (mass_inverse - tau_0)) + 1e-4 * np.sqrt(scale)


def test_a_zero_gradient_is_mass_inverse(model):
    q, tau_0, tau_min, tau_max, _ = problem(model, 7)
    expected = TorqueQP(model, "mass_inverse", "dual", tau_min, tau_max).solve(q, tau_0)
    for solver in ("primal", "dual"):
        qp = TorqueQP(model, "lyapunov", solver, tau_min, tau_max,
                      gradient=lambda: np.zeros(model.n))
        assert_allclose(qp.solve(q, tau_0), expected, atol=1e-6)


def test_the_metric_is_the_inverse_of_the_dual_weight(model):
    """Sherman-Morrison: W = M - k/(1 + k) (M g)(M g)^T / s inverts Pi = M^-1 + k g g^T / s."""
    q, _, _, _, g = problem(model, 3)
    qp = TorqueQP(model, "lyapunov", "dual", gradient=lambda: g)
    assert_allclose(qp.weight(q) @ qp.inverse_weight(q), np.eye(model.n), atol=1e-9)


def test_every_law_declares_a_default_metric():
    for name in law_names():
        assert law_class(name).default_qp_weighting in METRICS
        assert resolve_weighting("default", law_class(name)) in METRICS
    assert resolve_weighting("mass_inverse", law_class("passivity")) == "mass_inverse"


@pytest.mark.parametrize("weighting, reason", [
    ("default", "unknown weighting 'default'; use identity, diagonal, mass_inverse, lyapunov "
                "(default: resolve_weighting with the law)"),
    ("kinetic", "unknown weighting 'kinetic'; use identity, diagonal, mass_inverse, lyapunov"),
])
def test_the_qp_refuses_a_name_it_does_not_solve(model, weighting, reason):
    with pytest.raises(TorqueControlError) as info:
        TorqueQP(model, weighting)
    assert str(info.value) == reason


def test_lyapunov_without_the_laws_gradient_is_refused(model):
    with pytest.raises(TorqueControlError, match="weighting lyapunov: needs the law's gradient"):
        TorqueQP(model, "lyapunov")


def test_the_setting_takes_lyapunov_and_default_and_refuses_others(model):
    base = {"torque_limits": 100.0, "torque_qp.enabled": True}
    for weighting in torque_qp.WEIGHTINGS:
        assert controller_settings({**base, "torque_qp.weighting": weighting},
                                   model.n).qp_weighting == weighting
    with pytest.raises(TorqueControlError, match="^torque_qp.weighting: unknown 'clf'; valid "
                                                 ".*identity, diagonal, mass_inverse, lyapunov, "
                                                 "default$"):
        controller_settings({**base, "torque_qp.weighting": "clf"}, model.n)


def test_default_follows_the_law_live(model):
    """`default` is the active law's metric: a law switch rebuilds the QP when it changes."""
    laws = {law_class(n).default_qp_weighting: n for n in law_names()}
    assert len(laws) >= 2, "every law has the same default: nothing to switch"
    (first_metric, first), (second_metric, second) = list(laws.items())[:2]
    c = Controller(model, {"controller_type": first, "torque_limits": 20.0,
                           "torque_qp.enabled": True, "torque_qp.weighting": "default"})
    assert c.qp.weighting == first_metric
    c.apply({"controller_type": second})
    assert c.qp.weighting == second_metric
    c.apply({"torque_qp.weighting": "lyapunov"})
    assert c.qp.weighting == "lyapunov"
    c.set_trajectory(standard_sinusoid(model, 1.0).to_points(1e-3), 0)
    q, v, _ = c.trajectory.sample(0.0)
    for k in range(50):  # the gradient is the active law's (and in a blend the new one's)
        tau = c.compute(k * 1_000_000, q, v)
        assert np.all(np.abs(tau) <= 20.0)


class CheckedLyapunovQP:
    """Along a closed loop: the dual solves, the primal solves the same problem alongside,
    and each step with an active limit checks the bound against mass_inverse (|g^T d*| <=
    |g^T d_m|, the bracket of the bound being <= 0 there)."""

    def __init__(self, model, limits, law):
        self.gradient = law.lyapunov_torque_gradient
        self.dual, self.primal = (TorqueQP(model, "lyapunov", s, -limits, limits,
                                           gradient=self.gradient) for s in ("dual", "primal"))
        self.mass_inverse = TorqueQP(model, "mass_inverse", "dual", -limits, limits)
        self.max_difference = self.max_excess = 0.0

    def solve(self, q, tau_0):
        tau = self.dual.solve(q, tau_0)
        self.max_difference = max(self.max_difference,
                                  float(np.max(np.abs(tau - self.primal.solve(q, tau_0)))))
        if self.dual.active_limits:
            g = self.gradient()
            kept = abs(g @ (tau - tau_0))
            allowed = abs(g @ (self.mass_inverse.solve(q, tau_0) - tau_0))
            self.max_excess = max(self.max_excess, (kept - allowed) / (1.0 + allowed))
        return tau


@pytest.mark.parametrize("name", ["computed_torque", "passivity", "pd_gravity"])
def test_along_a_saturated_run_the_solvers_agree_and_the_bound_holds(name):
    from torque_control_sim.harness import simulate
    from torque_control_sim.scenarios import build_scenario

    scenario = build_scenario("saturation")
    model = scenario.nominal
    law = make_law(name, model)
    qp = CheckedLyapunovQP(model, scenario.torque_limits, law)
    result = simulate(law, scenario.make_plant(), standard_sinusoid(model, 4.0), 4.0,
                      torque_qp=qp)
    assert qp.dual.steps_with_active_limits > 100  # the scenario does saturate
    assert result.metrics.limit_violations == 0
    assert qp.max_difference < 1e-6
    assert qp.max_excess < 1e-6
    assert qp.dual.fallbacks == qp.primal.fallbacks == 0


@pytest.mark.parametrize("name", ["computed_torque", "passivity"])
def test_sim_torque_qp_default_runs_the_laws_metric(name):
    """`torque-control sim --torque-qp default`, as a user runs it: the metric is the law's."""
    import json
    import os
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "torque_control_ros.cli", "sim", "--controller",
                          name, "--scenario", "saturation", "--duration", "0.2", "--torque-qp",
                          "default", "--json"], capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["torque_qp"] == "default"
    assert summary["qp_metric"] == law_class(name).default_qp_weighting
