"""Claims of the reference text in closed loop: the iiwa in PyBullet at 1 kHz, fixed seeds.

Runs are shared between tests through module fixtures. A claim that does not hold in
simulation is an xfail(strict=True) whose reason gives the measured figures.
"""

import numpy as np
import pytest

from torque_control.gains import IIWA_REFERENCE_INERTIA
from torque_control.laws import gains_class, law_names, make_law
from torque_control.torque_qp import TorqueQP
from torque_control.trajectories import Sinusoid, hold, standard_sinusoid
from torque_control_sim.harness import simulate
from torque_control_sim.scenarios import build_scenario

DURATION = 10.0
PERIOD = 2.0  # repetitive task: every joint at 0.5 Hz, 5 periods
# Exact-model floor of a 1 kHz loop on PyBullet: its semi-implicit Euler makes v_k the
# backward difference of q (v at t_k - dt/2), so the loop sees ed ~ dt/2 a_d and settles at
# e ~ (Kv/Kp) dt/2 a_d = (2 zeta/w) dt/2 a_d: 4.4e-4 rad RMS at w = 20 rad/s. w = 100 rad/s
# (Kv dt = 0.2, still far from the 1 kHz stability limit Kv dt = 2) brings it below 1e-4.
# Passivity: e ~ dt/2 a_d / Lambda, so Lambda = 250 1/s, with Kv = 80 m_ref (Kv / M_ii up to
# 530 1/s on joint 1) instead of the w-rule, which would put Kv / M_11 at 1300 1/s.
W_EXACT = 100.0
PASSIVITY_KV = 80.0 * np.array(IIWA_REFERENCE_INERTIA)
PASSIVITY_LAMBDA = 250.0


def loop(law, plant, trajectory, duration, q_offset):
    """The harness loop, started q_offset [rad] away from q_d(0); (t, ||e||, states)."""
    q0, v0, _ = trajectory.sample(0.0)
    plant.reset(q0 + q_offset, v0)
    steps = int(round(duration / plant.dt))
    times, errors, states = np.empty(steps), np.empty(steps), []
    for k in range(steps):
        t, q, v = plant.state()
        q_d, v_d, a_d = trajectory.sample(t)
        plant.step(law.compute(t, q, v, q_d, v_d, a_d))
        times[k], errors[k] = t, np.linalg.norm(q_d - q)
        states.append(law.state())
    return times, errors, {key: np.array([s[key] for s in states]) for key in states[0]
                           if np.ndim(states[0][key]) == 0}


def stated_uncertainty(scenario):
    """The scenario's stated uncertainty as a parameter box: inertia scale range, payload
    mass range, a payload radius of twice the stated centre-of-mass distance."""
    u = scenario.uncertainty
    return dict(parameter_range=max(abs(1.0 - s) for s in u.inertia_scale),
                payload_mass_max=max(u.payload_mass),
                payload_radius=2.0 * float(np.linalg.norm(u.payload_com)))


def per_period_rms(result):
    e2 = np.sum((result.q_d - result.q) ** 2, axis=1)
    per = int(round(PERIOD / (result.t[1] - result.t[0])))
    return np.sqrt(e2[:len(e2) // per * per].reshape(-1, per).mean(axis=1))


# --- 1. exact model --------------------------------------------------------------------
@pytest.fixture(scope="module")
def nominal():
    return build_scenario("nominal")


@pytest.fixture(scope="module")
def exact_runs(nominal):
    model = nominal.nominal
    trajectory = standard_sinusoid(model, DURATION)
    laws = {"computed_torque": gains_class("computed_torque").from_frequency(W_EXACT),
            "passivity": gains_class("passivity")(kp=tuple(PASSIVITY_LAMBDA * PASSIVITY_KV),
                                                  kv=tuple(PASSIVITY_KV))}
    return {name: simulate(make_law(name, model, g), nominal.make_plant(), trajectory)
            for name, g in laws.items()}


@pytest.mark.parametrize("name", ["computed_torque", "passivity"])
def test_exact_model_tracks_below_1e_4_rad(exact_runs, name):
    assert exact_runs[name].metrics.rms_error < 1e-4


def test_pd_gravity_converges_on_a_set_point(nominal):
    model = nominal.nominal
    target = standard_sinusoid(model).q0
    offset = np.random.default_rng(0).uniform(-0.2, 0.2, model.n)
    _, errors, states = loop(make_law("pd_gravity", model), nominal.make_plant(),
                             hold(target, 5.0), 5.0, offset)
    assert errors[0] > 0.2 and errors[-1] < 1e-4
    assert states["V"][-1] < 1e-6 * states["V"][0]


# --- 4. Lyapunov functions along exact-model runs -------------------------------------
@pytest.fixture(scope="module")
def lyapunov_runs(nominal):
    model = nominal.nominal
    trajectory = standard_sinusoid(model, DURATION)
    offset = np.random.default_rng(1).uniform(-0.05, 0.05, model.n)
    return {name: loop(make_law(name, model), nominal.make_plant(), trajectory, 2.0, offset)
            for name in law_names() if name != "pd_gravity"}


@pytest.mark.parametrize("name", [n for n in law_names() if n != "pd_gravity"])
def test_lyapunov_function_decreases_on_the_exact_model(lyapunov_runs, name):
    """No step raises V by more than 1e-6 V_0 (the 1 kHz floor: once V is small, the dt/2
    velocity bias of the plant shows) and V ends below V_0 / 2. The robust laws stay in their
    boundary layer, where V still decreases with an exact model."""
    _, _, states = lyapunov_runs[name]
    V = states["V"]
    assert np.max(np.diff(V)) <= 1e-6 * V[0]
    assert V[-1] < 0.5 * V[0]
    assert np.all(states.get("in_boundary_layer", 1.0) == 1.0)


# --- 2./3. payload, repetitive task ----------------------------------------------------
@pytest.fixture(scope="module")
def payload_runs():
    """Adaptive boxes and the passivity robust rho = ||pi - pi_0|| (3.05) come from the stated
    uncertainty. Robust inverse dynamics runs with its default rho (inertia +-10 %): the
    text's bound refuses this payload (alpha = ||M^-1 M^ - I|| ~ 6.5 >= 1, see test_bounds)."""
    scenario = build_scenario("payload")
    model = scenario.nominal
    standard = standard_sinusoid(model)
    trajectory = Sinusoid(standard.q0, standard.amplitude, 1.0 / PERIOD, 0.0, DURATION)
    box = stated_uncertainty(scenario)
    gains = {name: gains_class(name)() for name in ("computed_torque", "robust_inverse_dynamics")}
    gains["passivity_robust"] = gains_class("passivity_robust").from_uncertainty(model, **box)
    gains.update({name: gains_class(name)(**box) for name in
                  ("adaptive_inverse_dynamics", "passivity_adaptive")})
    return {name: simulate(make_law(name, model, g), scenario.make_plant(), trajectory)
            for name, g in gains.items()}


@pytest.mark.parametrize("name", ["robust_inverse_dynamics", "passivity_robust"])
def test_robust_laws_stay_in_the_boundary_layer_below_a_third_of_E0(payload_runs, name):
    e0 = payload_runs["computed_torque"].metrics.rms_error
    run = payload_runs[name]
    assert np.all(run.signals["in_boundary_layer"] == 1.0)
    assert run.metrics.rms_error < e0 / 3.0


@pytest.fixture(scope="module")
def payload_standard_runs():
    """The same claim on the standard motion (joints at 0.2 ... 0.5 Hz, faster wrist)."""
    scenario = build_scenario("payload")
    model = scenario.nominal
    gains = {"computed_torque": gains_class("computed_torque")(),
             "robust_inverse_dynamics": gains_class("robust_inverse_dynamics")(),
             "passivity_robust": gains_class("passivity_robust").from_uncertainty(
                 model, **stated_uncertainty(scenario))}
    return {name: simulate(make_law(name, model, g), scenario.make_plant(),
                           standard_sinusoid(model, DURATION)) for name, g in gains.items()}


@pytest.mark.parametrize("name", [
    "robust_inverse_dynamics",
    pytest.param("passivity_robust", marks=pytest.mark.xfail(strict=True, reason=(
        "measured on the standard motion: 0.421 rad RMS vs E0 = 0.768 (0.55 E0); the 1 kHz "
        "loop needs rho/eps <= 3e-4 (lambda_max(M^-1 Y Y^T) ~ 7e5 from the 1e-3 kg m^2 "
        "wrist), which leaves the robust term too weak")))])
def test_robust_laws_below_a_third_of_E0_on_the_standard_motion(payload_standard_runs, name):
    e0 = payload_standard_runs["computed_torque"].metrics.rms_error
    run = payload_standard_runs[name]
    assert np.all(run.signals["in_boundary_layer"] == 1.0)
    assert run.metrics.rms_error < e0 / 3.0


@pytest.mark.parametrize("name", ["adaptive_inverse_dynamics", "passivity_adaptive"])
def test_adaptive_laws_end_below_a_tenth_of_E0(payload_runs, name):
    e0 = payload_runs["computed_torque"].metrics.rms_error
    assert payload_runs[name].metrics.final_rms_error < e0 / 10.0


@pytest.mark.parametrize("name", ["adaptive_inverse_dynamics", "passivity_adaptive"])
def test_adaptive_error_decreases_period_after_period(payload_runs, name):
    rms = per_period_rms(payload_runs[name])
    assert len(rms) == 5 and np.all(np.diff(rms) < 0.0)


@pytest.mark.parametrize("name", [
    pytest.param("robust_inverse_dynamics", marks=pytest.mark.xfail(strict=True, reason=(
        "measured: per-period RMS 0.0455, 0.0480, 0.0533, 0.0607 rad (periods 2-5), and on "
        "to 0.140 by period 10 of a 20 s run (x1.18 per period): the payload breaks the "
        "design's premise alpha < 1 (alpha ~ 6.5) and the boundary-layer loop slowly "
        "diverges"))),
    "passivity_robust"])
def test_robust_error_stays_flat_period_after_period(payload_runs, name):
    rms = per_period_rms(payload_runs[name])[1:]  # the first period holds the transient
    assert rms.max() < 1.1 * rms.min()


# --- 5. torque QP under saturation -----------------------------------------------------
class CheckedQP:
    """The dual solves; the primal solves the same problem alongside, for the comparison."""

    def __init__(self, model, limits, weighting):
        self.dual = TorqueQP(model, weighting, "dual", -limits, limits)
        self.primal = TorqueQP(model, weighting, "primal", -limits, limits)
        self.max_difference = 0.0

    def solve(self, q, tau_0):
        tau = self.dual.solve(q, tau_0)
        self.max_difference = max(self.max_difference,
                                  float(np.max(np.abs(tau - self.primal.solve(q, tau_0)))))
        return tau


@pytest.fixture(scope="module")
def saturation_runs():
    scenario = build_scenario("saturation")
    model = scenario.nominal
    trajectory = standard_sinusoid(model, DURATION)
    qps = {"clipping": None,
           "mass_inverse": CheckedQP(model, scenario.torque_limits, "mass_inverse"),
           "identity": CheckedQP(model, scenario.torque_limits, "identity")}
    runs = {name: simulate(make_law("computed_torque", model), scenario.make_plant(),
                           trajectory, torque_qp=qp) for name, qp in qps.items()}
    return runs, qps


def test_qp_runs_have_no_limit_violation_and_solvers_agree(saturation_runs):
    runs, qps = saturation_runs
    assert runs["clipping"].metrics.limit_violations > 0  # the scenario does saturate
    for name in ("mass_inverse", "identity"):
        assert runs[name].metrics.limit_violations == 0
        assert qps[name].max_difference < 1e-6
        assert qps[name].dual.steps_with_active_limits > 0
        assert qps[name].dual.fallbacks == qps[name].primal.fallbacks == 0


def test_mass_inverse_weighting_tracks_better_than_clipping(saturation_runs):
    runs, _ = saturation_runs
    assert runs["mass_inverse"].metrics.rms_error < runs["clipping"].metrics.rms_error
    # Identity weighting is clipping (docs/math.md section 7): the same run.
    assert runs["identity"].metrics.rms_error == pytest.approx(
        runs["clipping"].metrics.rms_error, rel=1e-12)
