"""Adaptive inverse dynamics under unmodelled dynamics: pi^ drifts, the law must stay sane.

On the friction scenario (unmodelled viscous + Coulomb friction) the estimate has no true
value to converge to and drifts. Before pi^ was kept physically consistent, the last body's
first moment drifted into |m c|^2 / m > I, M^ lost positive definiteness, and the 10 s run
diverged: 3.59 rad RMS (computed torque: 0.163), max |tau| 4.1e6 N m, 33913 commanded
samples outside the limits, the nominal-M fallback active 69 % of the time.
Measured with the fix: 0.150 rad RMS, max |tau| 58 N m, no violation, no fallback.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control import design, inertia_param
from torque_control.laws import make_law
from torque_control.model import RobotModel
from torque_control_sim.experiment import prepare_run
from torque_control_sim.scenarios import build_scenario

DURATION = 10.0
RMS_RATIO = 1.5  # of computed torque's RMS error on the same run (measured: 0.92; was 22)


def central_inertia_min_eigenvalues(pi):
    """Per body, lambda_min(m I_c), m I_c = m I - (|h|^2 1 - h h^T) (>= 0 for a physically
    consistent body; computed here from the definition, not by the law's code)."""
    bodies = pi.reshape(-1, 10)
    m, h = bodies[:, 0], bodies[:, 1:4]
    inertia = bodies[:, [[4, 5, 7], [5, 6, 8], [7, 8, 9]]]
    hh = np.einsum("bi,bi->b", h, h)[:, None, None]
    scaled = m[:, None, None] * inertia - hh * np.eye(3) + h[:, :, None] * h[:, None, :]
    return np.linalg.eigvalsh(scaled)[:, 0]


def pseudo_inertia_min_eigenvalues(pi):
    """Per body, lambda_min(J) (> 0: fully physically consistent)."""
    return np.linalg.eigvalsh(inertia_param.pseudo_inertia(pi.reshape(-1, 10)))[:, 0]


@pytest.fixture(scope="module")
def friction_runs():
    scenario = build_scenario("friction")
    results = {}
    for name in ("computed_torque", "adaptive_inverse_dynamics"):
        run = prepare_run(name, scenario, DURATION)
        try:
            results[name] = run.simulate()
        finally:
            run.close()
    return scenario, results


def test_adaptive_inverse_dynamics_stays_bounded_under_unmodelled_friction(friction_runs):
    scenario, runs = friction_runs
    run = runs["adaptive_inverse_dynamics"]
    assert run.metrics.limit_violations == 0
    assert np.all(np.abs(run.tau_cmd) <= scenario.torque_limits)
    assert run.metrics.rms_error < RMS_RATIO * runs["computed_torque"].metrics.rms_error


def test_the_drifting_estimate_stays_physically_consistent(friction_runs):
    _, runs = friction_runs
    signals = runs["adaptive_inverse_dynamics"].signals
    assert np.all(signals["mass_fallback"] == 0.0)  # M^ never rejected by the guard
    assert min(central_inertia_min_eigenvalues(p).min() for p in signals["pi_hat"]) >= 0.0
    # J > 0 up to rounding: the drift takes a body to the consistent set's boundary, which
    # the estimate approaches and never crosses (eigvalsh's rounding ~1e-19 kg m^2 there)
    assert min(pseudo_inertia_min_eigenvalues(p).min() for p in signals["pi_hat"]) > -1e-15


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


def payload_gains(model, name):
    """Designed gains with a box that holds a 3 kg payload within 0.1 m of the flange."""
    return design.default_gains(model, name, design.Uncertainty(payload_mass=(0.0, 3.0)))


def test_an_inconsistent_first_moment_gets_the_inertia_it_needs(model):
    law = make_law("adaptive_inverse_dynamics", model,
                   payload_gains(model, "adaptive_inverse_dynamics"))
    bad = model.pi.copy()
    h_bad = np.array([0.02, 0.04, 0.006])
    bad[-9:-6] = h_bad  # |m c|^2 / m = 6.7e-3 > I = 1.1e-3 kg m^2
    assert central_inertia_min_eigenvalues(bad)[-1] < 0.0
    law.pi_hat = bad
    pi_hat = law.pi_hat.copy()
    assert_allclose(pi_hat[:-6], bad[:-6])  # the other bodies, the last body's m and h
    assert np.all(pi_hat[[-6, -4, -1]] >= bad[[-6, -4, -1]])  # its inertia is raised
    assert central_inertia_min_eigenvalues(pi_hat)[-1] >= 0.0
    assert pseudo_inertia_min_eigenvalues(pi_hat).min() > 0.0  # J > 0: consistent
    assert np.all(pi_hat >= law.estimate.lower) and np.all(pi_hat <= law.estimate.upper)


def test_passivity_adaptive_estimate_is_only_box_projected(model):
    law = make_law("passivity_adaptive", model, payload_gains(model, "passivity_adaptive"))
    bad = model.pi.copy()
    bad[-10 + 1:-10 + 4] = [0.02, 0.04, 0.006]
    law.pi_hat = bad
    assert_allclose(law.pi_hat, bad)


def eigen_clamp(bodies, floor, lift):
    """The repair by definition: Sigma_c's eigenvalues <= floor set to lift (numpy eigh)."""
    out = bodies.copy()
    m, h = out[:, 0], out[:, 1:4]
    J = inertia_param.pseudo_inertia(out)
    hh = h[:, :, None] * h[:, None, :] / m[:, None, None]
    lam, U = np.linalg.eigh(J[:, :3, :3] - hh)
    refused = lam[:, 0] <= floor
    lam = np.where(lam <= floor[:, None], lift[:, None], lam)
    J[:, :3, :3] = np.einsum("bij,bj,bkj->bik", U, lam, U) + hh
    out[refused] = inertia_param.parameters(J[refused])
    return out, int(refused.sum())


def test_the_repair_is_the_eigenvalue_clamp(model):
    """make_consistent (eigvalsh + the low eigenvalue's direction by cross products) against
    the clamp by eigh: random bodies with grown first moments (one low eigenvalue), flat ones
    (two low) and symmetric ones (near-equal eigenvalues)."""
    from torque_control.laws._adaptive import make_consistent

    rng = np.random.default_rng(3)
    nominal = model.pi.reshape(-1, 10)
    floor = np.full(len(nominal), 1e-7)
    repaired = 0
    for trial in range(300):
        bodies = nominal.copy()
        bodies[:, 1:4] *= 1.0 + rng.uniform(0.0, 3.0, (len(bodies), 1))
        bodies[:, 4:10] *= 1.0 + rng.normal(0.0, 0.2, (len(bodies), 6))
        if trial % 3 == 1:  # flat: two moments about the centre of mass near zero
            bodies[:, 1:4] = 0.0
            bodies[:, [4, 6, 9]] = [1e-9, 1e-9, 2e-9]
            bodies[:, [5, 7, 8]] = 0.0
        elif trial % 3 == 2:  # a sphere's inertia: three equal eigenvalues before the shift
            bodies[:, [5, 7, 8]] = 0.0
            bodies[:, [4, 6, 9]] = bodies[:, [4]]
        expected, count = eigen_clamp(bodies, floor, 2 * floor)
        got = bodies.copy()
        assert make_consistent(got, floor, 2 * floor) == count
        assert_allclose(got, expected, rtol=0, atol=1e-13 * np.abs(expected).max())
        repaired += count
    assert repaired > 500
