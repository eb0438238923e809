"""The closed loop: its step order (the contract the ROS nodes reproduce), metrics, scenarios."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control import bounds
from torque_control.errors import TorqueControlError
from torque_control.laws import law_class
from torque_control.metrics import tracking_metrics
from torque_control.model import RobotModel
from torque_control.trajectories import standard_sinusoid
from torque_control_sim.harness import simulate
from torque_control_sim.experiment import design_gains, prepare_run
from torque_control_sim.scenarios import (SCENARIOS, build_scenario, required_torque_peaks,
                                          scenario_names)


@pytest.fixture(scope="module")
def nominal():
    return build_scenario("nominal")


def _fresh_law(run):
    return law_class(run.law.name)(run.scenario.nominal, run.law.gains)


def test_result_follows_the_loop_contract(nominal):
    run = prepare_run("robust_inverse_dynamics", nominal, 0.3)
    fractions = []
    result = run.simulate(progress=fractions.append)
    dt, steps = run.plant.dt, 300
    assert_allclose(fractions, np.arange(1, 11) / 10)
    assert_allclose(result.t, np.arange(steps) * dt, rtol=0, atol=0)
    q0, v0, _ = run.trajectory.sample(0.0)
    assert_allclose(result.q[0], q0, atol=1e-12)   # plant reset at the trajectory's start
    assert_allclose(result.v[0], v0, atol=1e-12)
    law = _fresh_law(run)
    for k in range(steps):  # each sample: reference at the state's time, then the law
        reference = run.trajectory.sample(result.t[k])
        for got, want in zip((result.q_d[k], result.v_d[k], result.a_d[k]), reference):
            assert_allclose(got, want, rtol=0, atol=0)
        tau = law.compute(result.t[k], result.q[k], result.v[k], *reference)
        assert_allclose(result.tau_cmd[k], tau, rtol=0, atol=1e-12)
    assert set(result.signals) == set(law.state())
    assert result.signals["V"].shape == (steps,)
    plant = run.scenario.make_plant(dt)  # the recorded torques replay the recorded states
    plant.reset(q0, v0)
    for k in range(steps - 1):
        plant.step(result.tau_cmd[k])
        assert_allclose(plant.state()[1], result.q[k + 1], rtol=0, atol=1e-12)


def test_exact_model_tracks_and_pd_lags(nominal):
    errors = {}
    for name in ("computed_torque", "pd_gravity"):
        run = prepare_run(name, nominal, 1.0)
        errors[name] = run.simulate().metrics
        run.close()
    assert errors["computed_torque"].rms_error < 1e-3  # plant == model: only the 1 ms delay
    assert errors["pd_gravity"].rms_error > 10 * errors["computed_torque"].rms_error
    assert errors["computed_torque"].limit_violations == 0


def test_saturation_is_counted_and_the_qp_keeps_commands_within_limits():
    scenario = build_scenario("saturation")
    peak, gravity_peak = required_torque_peaks(scenario.nominal)
    below = scenario.torque_limits < peak
    assert np.count_nonzero(below) == 2
    assert np.all(scenario.torque_limits[below] > gravity_peak[below])  # can hold itself up
    clipped = prepare_run("computed_torque", scenario, 3.5).simulate()  # saturates from 3.04 s
    qp_run = prepare_run("computed_torque", scenario, 3.5, torque_qp="mass_inverse")
    optimised = qp_run.simulate()
    limits = scenario.torque_limits
    assert clipped.metrics.limit_violations > 0
    assert np.all(np.abs(clipped.tau_applied) <= limits + 1e-12)
    assert clipped.metrics.saturation_time > 0.05
    assert optimised.metrics.limit_violations == 0
    assert optimised.metrics.saturation_time > 0.05
    assert_allclose(optimised.tau_applied, optimised.tau_cmd)  # nothing left to clip


def test_metrics_by_hand():
    dt = 0.1
    q = np.zeros((10, 2))
    q_d = np.zeros((10, 2))
    q_d[:, 0] = np.arange(10)  # ||e_k|| = k
    q_d[9, 1] = 1.0
    tau = np.zeros((10, 2))
    tau[3] = [5.0, -7.0]   # outside [-4, 4] on both joints
    tau[5] = [4.0, 0.0]    # at the limit: saturated, not a violation
    applied = np.clip(tau, -4.0, 4.0)
    m = tracking_metrics(dt, q, q_d, tau, applied, np.full(2, -4.0), np.full(2, 4.0))
    norm2 = np.arange(10.0) ** 2
    norm2[9] += 1.0
    assert_allclose(m.rms_error, np.sqrt(norm2.mean()))
    assert_allclose(m.max_error, np.sqrt(82.0))
    assert_allclose(m.final_rms_error, np.sqrt(norm2[8:].mean()))
    assert_allclose(m.rms_error_per_joint, [np.sqrt(np.mean(np.arange(10.0) ** 2)),
                                            np.sqrt(0.1)])
    assert_allclose(m.max_error_per_joint, [9.0, 1.0])
    assert m.max_abs_torque == 7.0
    assert m.limit_violations == 2
    assert_allclose(m.saturation_time, 2 * dt)
    assert_allclose(m.duration, 1.0)


def test_scenarios_differ_from_the_nominal_model_as_stated():
    assert scenario_names() == list(SCENARIOS)
    nominal_model = RobotModel.from_urdf("iiwa")
    masses = nominal_model.pi[::10]
    payload = build_scenario("payload", nominal_model)
    assert payload.nominal is nominal_model
    assert_allclose(payload.truth.pi[::10].sum() - masses.sum(), 3.0)
    assert payload.uncertainty.payload_mass == (0.0, 3.0)
    ratios = build_scenario("inertia_error", nominal_model, seed=1).truth.pi[::10] / masses
    other = build_scenario("inertia_error", nominal_model, seed=2).truth.pi[::10] / masses
    assert np.all((ratios >= 0.8) & (ratios <= 1.2)) and not np.allclose(ratios, other)
    assert build_scenario("friction", nominal_model).friction is not None
    assert build_scenario("disturbance", nominal_model).disturbance is not None
    with pytest.raises(TorqueControlError, match="valid names: nominal, payload") as info:
        build_scenario("windy")
    assert "\n" not in str(info.value)


def test_gains_are_designed_for_the_scenario_and_robot():
    payload = build_scenario("payload")
    trajectory = standard_sinusoid(payload.nominal, 2.0).to_points(1e-3)
    # A 3 kg payload: the nominal M^ gives alpha >= 1, so M^ = 2/(M_M + M_m) I is chosen.
    robust = design_gains("robust_inverse_dynamics", payload, trajectory)
    assert robust.mass_model == "scaled_identity" and 0.9 < robust.alpha < 1.0
    assert design_gains("passivity_robust", payload, trajectory).rho > 1.0
    assert design_gains("passivity_adaptive", payload, trajectory).payload_mass_max >= 3.0
    iiwa, panda = build_scenario("nominal"), build_scenario("nominal", "panda")
    kp_iiwa = np.asarray(design_gains("pd_gravity", iiwa, trajectory).kp)
    kp_panda = np.asarray(design_gains("pd_gravity", panda, trajectory).kp)
    assert_allclose(kp_iiwa, 400.0 * bounds.reference_inertia(iiwa.nominal))
    assert kp_panda[6] > 100 * kp_iiwa[6]  # the Panda's wrist is far heavier


def test_simulate_rejects_a_too_short_duration(nominal):
    run = prepare_run("pd_gravity", nominal, 1.0)
    with pytest.raises(TorqueControlError, match="shorter than one plant step"):
        simulate(run.law, run.plant, run.trajectory, 1e-5)


def test_robust_boundary_layer_is_designed_for_the_sampled_loop():
    scenario = build_scenario("inertia_error")
    run = prepare_run("robust_inverse_dynamics", scenario, 2.0)
    g = run.law.gains
    p22 = np.linalg.norm(run.law.P[7:, 7:], 2)
    assert g.alpha > 0.1 and g.rho > 1e3  # a real uncertainty, a large bound
    assert_allclose(g.eps, (1.0 + g.alpha) * g.rho * p22 * run.plant.dt)
    robust = run.simulate().metrics
    nominal_law = prepare_run("computed_torque", scenario, 2.0).simulate().metrics
    assert robust.rms_error < 0.5 * nominal_law.rms_error  # measured 0.0054 vs 0.019 rad
