"""Claims of the reference text in closed loop: the iiwa in PyBullet at 1 kHz, fixed seeds.

Runs are shared between tests through module fixtures. A claim that does not hold in
simulation is an xfail(strict=True) whose reason gives the measured figures.
"""

import numpy as np
import pytest

from torque_control import design
from torque_control.laws import law_names, make_law
from torque_control.torque_qp import TorqueQP
from torque_control.trajectories import Sinusoid, hold, standard_sinusoid
from torque_control_sim.harness import simulate
from torque_control_sim.scenarios import build_scenario

DURATION = 10.0
PERIOD = 2.0  # repetitive task: every joint at 0.5 Hz, 5 periods
LONG_PERIODS = 20  # the robust laws' flatness is checked over this many periods
# Exact-model floor of a 1 kHz loop on PyBullet: its semi-implicit Euler makes v_k the
# backward difference of q (v at t_k - dt/2), so the loop sees ed ~ dt/2 a_d and settles at
# e ~ (Kv/Kp) dt/2 a_d = (2 zeta/w) dt/2 a_d: 4.4e-4 rad RMS at the default w = 20 rad/s.
# w = 100 rad/s (Kv dt = 0.2, still far from the 1 kHz stability limit Kv dt = 2) brings it
# below 1e-4. Passivity: e ~ dt/2 a_d / Lambda, Lambda = w / (2 zeta), so Lambda = 250 1/s
# with Kv = 2 zeta w m_ref = 80 m_ref (w = 141 rad/s, zeta = 0.283; Kv / M_ii up to 530 1/s
# on the iiwa's joint 1) instead of zeta = 1, which would put Kv / M_11 at 1300 1/s.
W_EXACT = 100.0
PASSIVITY_W, PASSIVITY_ZETA = np.sqrt(80.0 * 250.0), 0.5 * 80.0 / np.sqrt(80.0 * 250.0)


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
    laws = {"computed_torque": design.default_gains(model, "computed_torque",
                                                    bandwidth=W_EXACT),
            "passivity": design.default_gains(model, "passivity", bandwidth=PASSIVITY_W,
                                              damping=PASSIVITY_ZETA)}
    runs = {name: simulate(make_law(name, model, g), nominal.make_plant(), trajectory)
            for name, g in laws.items()}
    runs.update({f"{name} (default gains)": simulate(make_law(name, model),
                                                     nominal.make_plant(), trajectory)
                 for name in laws})
    return runs


@pytest.mark.parametrize("name", ["computed_torque", "passivity"])
def test_exact_model_tracks_below_1e_4_rad(exact_runs, name):
    assert exact_runs[name].metrics.rms_error < 1e-4


@pytest.mark.parametrize("name", ["computed_torque", "passivity"])
def test_exact_model_tracks_below_1e_3_rad_with_the_default_gains(exact_runs, name):
    assert exact_runs[f"{name} (default gains)"].metrics.rms_error < 1e-3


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
    velocity bias of the plant shows) and V ends below V_0 / 2. With the exact model the
    designed rho is 0: the robust laws are their nominal laws."""
    _, _, states = lyapunov_runs[name]
    V = states["V"]
    assert np.max(np.diff(V)) <= 1e-6 * V[0]
    assert V[-1] < 0.5 * V[0]


# --- 2./3. payload, repetitive task ----------------------------------------------------
def designed_runs(scenario, trajectory, names):
    """Each law with its default gains designed for the scenario's stated uncertainty (rho,
    alpha and M^ from the bounds, the adaptive boxes) and this motion."""
    model = scenario.nominal
    return {name: simulate(make_law(name, model, design.default_gains(
                model, name, scenario.uncertainty, trajectory)),
                scenario.make_plant(), trajectory) for name in names}


@pytest.fixture(scope="module")
def payload_runs():
    """The robust laws' rho come from the stated uncertainty: passivity robust's
    rho = ||pi - pi_0|| = 3.05; robust inverse dynamics' nominal M^ gives alpha ~ 7 >= 1, so
    the design takes M^ = 2/(M_M + M_m) I (alpha < 1, see test_bounds)."""
    scenario = build_scenario("payload")
    standard = standard_sinusoid(scenario.nominal)
    trajectory = Sinusoid(standard.q0, standard.amplitude, 1.0 / PERIOD, 0.0, DURATION)
    return designed_runs(scenario, trajectory, (
        "computed_torque", "robust_inverse_dynamics", "passivity_robust",
        "adaptive_inverse_dynamics", "passivity_adaptive"))


@pytest.mark.parametrize("name", ["robust_inverse_dynamics", "passivity_robust"])
def test_robust_laws_stay_on_the_sliding_surface_below_a_third_of_E0(payload_runs, name):
    """The implicit term (the default) keeps w+ = 0 (`in_boundary_layer`) on every step."""
    e0 = payload_runs["computed_torque"].metrics.rms_error
    run = payload_runs[name]
    assert np.all(run.signals["in_boundary_layer"] == 1.0)
    assert run.metrics.rms_error < e0 / 3.0


@pytest.fixture(scope="module")
def payload_standard_runs():
    """The same claim on the standard motion (joints at 0.2 ... 0.5 Hz, faster wrist)."""
    scenario = build_scenario("payload")
    return designed_runs(scenario, standard_sinusoid(scenario.nominal, DURATION),
                         ("computed_torque", "robust_inverse_dynamics", "passivity_robust"))


@pytest.mark.parametrize("name", ["robust_inverse_dynamics", "passivity_robust"])
def test_robust_laws_below_a_third_of_E0_on_the_standard_motion(payload_standard_runs, name):
    """With the boundary layer passivity robust missed this (0.421 rad vs E0 = 0.768: the
    1 kHz loop caps rho/eps at 3e-4); the implicit term is not capped."""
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


@pytest.fixture(scope="module")
def robust_long_runs():
    """The robust laws over 20 periods of the repetitive task (40 s)."""
    scenario = build_scenario("payload")
    standard = standard_sinusoid(scenario.nominal)
    trajectory = Sinusoid(standard.q0, standard.amplitude, 1.0 / PERIOD, 0.0,
                          LONG_PERIODS * PERIOD)
    return designed_runs(scenario, trajectory, ("robust_inverse_dynamics", "passivity_robust"))


@pytest.mark.parametrize("name", ["robust_inverse_dynamics", "passivity_robust"])
def test_robust_error_stays_flat_period_after_period(robust_long_runs, name):
    """With the default rho (inertia +-10 %) and the nominal M^ (alpha ~ 7 under this payload)
    robust inverse dynamics grew x1.18 per period (0.140 rad by period 10); designed for the
    payload it stays flat over 20 periods."""
    rms = per_period_rms(robust_long_runs[name])
    assert len(rms) == LONG_PERIODS
    rms = rms[1:]  # the first period holds the transient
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


# --- the same claims on generated arms (arms.py), with the standard motion ------------
@pytest.fixture(scope="module", params=["planar2", "arm6"])
def generated_payload_runs(request, tmp_path_factory):
    """A 2-joint planar arm and a 6-joint arm whose third joint is prismatic, under the
    payload: every gain designed from the arm (nothing tuned on it)."""
    import arms

    path = arms.write_arm(str(tmp_path_factory.mktemp("arms")), request.param)
    scenario = build_scenario("payload", path)
    return request.param, designed_runs(
        scenario, standard_sinusoid(scenario.nominal, DURATION),
        ("computed_torque", "robust_inverse_dynamics", "passivity_robust",
         "adaptive_inverse_dynamics", "passivity_adaptive"))


def test_generated_arms_keep_the_robust_and_adaptive_claims(generated_payload_runs):
    _, runs = generated_payload_runs
    e0 = runs["computed_torque"].metrics.rms_error
    for name in ("robust_inverse_dynamics", "passivity_robust"):
        assert runs[name].metrics.rms_error < e0 / 3.0, name
        assert np.all(runs[name].signals["in_boundary_layer"] == 1.0), name
    for name in ("adaptive_inverse_dynamics", "passivity_adaptive"):
        assert runs[name].metrics.final_rms_error < e0 / 10.0, name
