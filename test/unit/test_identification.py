"""Friction columns, base parameters and the identification core, by identities (issue 23).

The regressor with friction columns times (pi, b, f_c) is RNEA plus the friction torque; the
base parameters reproduce the full set's torques on states they were not found from; exact
torques of a known truth (payload + friction) give that truth back."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control import inertia_param
from torque_control.base_parameters import BaseParameters, parameter_names
from torque_control.errors import TorqueControlError
from torque_control.excitation import FourierExcitation, _coefficients
from torque_control.friction import friction_regressor, friction_torque, regressor_with_friction
from torque_control.identification import (Samples, filtered_samples, identify,
                                           nominal_prediction)
from torque_control.model import RobotModel

B = np.array([1.2, 4.0, 0.3, 1.05, 0.025, 0.0175, 0.002])   # N m s/rad
FC = np.array([2.9, 10.0, 0.72, 2.6, 0.062, 0.044, 0.005])  # N m


@pytest.fixture(scope="module")
def iiwa():
    return RobotModel.from_urdf("iiwa")


def random_states(model, count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (rng.uniform(model.limits.lower, model.limits.upper),
               *rng.uniform(-1.5, 1.5, (2, model.n)))


def test_regressor_with_friction_is_rnea_plus_friction(iiwa):
    for q, v, a in random_states(iiwa, 20, 1):
        W = regressor_with_friction(iiwa, q, v, a, 0.05)
        assert_allclose(W @ np.concatenate([iiwa.pi, B, FC]),
                        iiwa.inverse_dynamics(q, v, a) + friction_torque(v, B, FC, 0.05),
                        rtol=1e-10, atol=1e-10)


def test_friction_regressor_refuses_a_smoothing_velocity_not_above_zero():
    with pytest.raises(TorqueControlError, match="smoothing velocity must be > 0 rad/s"):
        friction_regressor(np.zeros(3), 0.0)


def test_base_parameters_reproduce_the_full_sets_torques(iiwa):
    base = BaseParameters.structural(iiwa, friction=True, seed=0)
    assert base.rank < base.p  # the iiwa has unidentifiable combinations
    assert len(base.names(parameter_names(iiwa) + [f"f{i}" for i in range(14)])) == base.rank
    rng = np.random.default_rng(2)
    pi = np.concatenate([iiwa.pi * rng.uniform(0.5, 1.5, iiwa.pi.size), B, FC])
    for q, v, a in random_states(iiwa, 30, 3):  # states the base was not found from
        W = regressor_with_friction(iiwa, q, v, a)
        full = W @ pi
        assert_allclose(base.columns(W) @ base.project(pi), full, rtol=1e-8,
                        atol=1e-8 * np.abs(full).max())
        assert_allclose(base.columns(W) @ (base.matrix() @ pi), full, rtol=1e-8,
                        atol=1e-8 * np.abs(full).max())


def test_base_parameters_of_no_motion_are_refused():
    with pytest.raises(TorqueControlError, match="no motion excites any parameter"):
        BaseParameters.from_regressor(np.zeros((10, 4)))


def excitation(model, period=4.0, seed=0, scale=0.4):
    x = np.random.default_rng(seed).standard_normal(2 * model.n * 2) * scale
    return FourierExcitation(model.neutral() + 0.3, *_coefficients(x, model.n, 3), period)


def exact_samples(truth, traj, dt=0.01, friction=True):
    t = np.arange(dt, traj.duration, dt)
    q, v, a = (np.array(x) for x in zip(*(traj.sample(s) for s in t)))
    tau = np.array([truth.inverse_dynamics(*x) for x in zip(q, v, a)])
    if friction:
        tau += friction_torque(v, B, FC, 0.05)
    return Samples(q, v, a, tau, "exact")


def test_identify_recovers_a_known_payload_and_friction(iiwa):
    truth = iiwa.with_payload(2.5, (0.01, -0.02, 0.06))
    samples = exact_samples(truth, excitation(iiwa))
    # exact torques determine every parameter: no pull toward the URDF needed
    fit = identify(iiwa, [samples], ("payload", "friction"), regularisation=0.0)
    payload = fit.payload_summary()
    assert_allclose(payload["mass"], 2.5, rtol=1e-5)
    assert_allclose(payload["com"], [0.01, -0.02, 0.06], atol=1e-6)  # 1 um
    assert_allclose(fit.viscous, B, rtol=1e-5, atol=1e-5)  # N m s/rad
    assert_allclose(fit.coulomb, FC, rtol=1e-5, atol=1e-5)  # N m
    # the default pull toward the URDF (1e-6 of the data) moves the smallest (the wrist's
    # 0.002 N m s/rad) by ~0.1 %
    default = identify(iiwa, [samples], ("payload", "friction"))
    assert_allclose(default.viscous, B, rtol=3e-3)
    assert_allclose(fit.predict(iiwa, samples), samples.tau, atol=1e-4 * np.abs(
        samples.tau).max())


def test_identify_links_is_consistent_and_reproduces_the_torques(iiwa):
    truth = iiwa.with_inertia_scale(np.linspace(0.8, 1.2, iiwa.n))
    samples = exact_samples(truth, excitation(iiwa, seed=1), friction=False)
    fit = identify(iiwa, [samples], ("links",))
    assert_allclose(fit.predict(iiwa, samples), samples.tau, atol=1e-4 * np.abs(
        samples.tau).max())
    J = inertia_param.pseudo_inertia(fit.pi.reshape(-1, 10))
    assert np.all(np.linalg.eigvalsh(J) > 0.0)  # every body physically consistent
    nominal = nominal_prediction(iiwa, samples)
    assert np.linalg.norm(nominal - samples.tau) > 10 * np.linalg.norm(
        fit.predict(iiwa, samples) - samples.tau)


def test_identify_refuses_recordings_without_motion(iiwa):
    q = np.tile(iiwa.neutral(), (200, 1))
    tau = np.array([iiwa.gravity(x) for x in q])
    rest = Samples(q, np.zeros_like(q), np.zeros_like(q), tau, "rest")
    with pytest.raises(TorqueControlError, match="do not excite the identified parameters"):
        identify(iiwa, [rest], ("payload", "friction"))


@pytest.mark.parametrize("modes, message", [
    (("payload", "links"), "not separable"),
    (("mass",), "unknown 'mass'"),
    ((), "unknown nothing"),
])
def test_identify_refuses_unknown_or_inseparable_modes(iiwa, modes, message):
    samples = exact_samples(iiwa, excitation(iiwa), friction=False)
    with pytest.raises(TorqueControlError, match=message):
        identify(iiwa, [samples], modes)


def test_filtered_samples_keep_a_slow_motions_derivative():
    t = np.arange(0.0, 4.0, 1e-3)
    q = np.sin(t)[:, None]
    s = filtered_samples(t, q, np.cos(t)[:, None], np.sin(t)[:, None], cutoff=20.0)
    assert_allclose(s.a, -np.sin(np.arcsin(np.clip(s.q, -1, 1))), atol=2e-3)
    assert "zero-phase" in s.description and "20 Hz" in s.description


@pytest.mark.parametrize("cutoff, count, message", [
    (600.0, 4000, r"cutoff must be in \(0, 500\) Hz"),
    (20.0, 10, "samples with increasing times needed"),
])
def test_filtered_samples_refuse_bad_input(cutoff, count, message):
    t = np.arange(count) * 1e-3
    x = np.zeros((count, 2))
    with pytest.raises(TorqueControlError, match=message):
        filtered_samples(t, x, x, x, cutoff)


def test_on_semi_implicit_euler_data_the_start_pairing_finds_the_point_mass(iiwa):
    """A step of v_k+1 = v_k + dt a(q_k, v_k, tau_k) (PyBullet's integrator) pairs its mean
    acceleration with its start state: the 3 kg point mass is found with < 1e-5 kg m^2 of
    inertia about its centre; the midpoint pairing (right for a continuous arm) puts ~2e-4
    there, a fifth of the iiwa's wrist inertia."""
    import pinocchio as pin

    truth = iiwa.with_payload(3.0, (0.0, 0.0, 0.05))
    x = np.random.default_rng(4).standard_normal(2 * iiwa.n * 4) * 0.15
    motion = FourierExcitation(0.5 * (iiwa.limits.lower + iiwa.limits.upper),
                               *_coefficients(x, iiwa.n, 5), 4.0, 2)
    dt, steps = 1e-3, 8000
    q, v, _ = motion.sample(0.0)
    rows = []
    for k in range(steps):
        q_d, v_d, a_d = motion.sample(k * dt)
        tau = truth.inverse_dynamics(q, v, a_d + 40.0 * (v_d - v) + 400.0 * (q_d - q))
        rows.append((k * dt, q, v, tau))
        v = v + dt * pin.aba(truth.model, truth.data, q, v, tau)
        q = q + dt * v
    t, Q, V, T = (np.array(c) for c in zip(*rows))
    inertia = {}
    for pairing in ("start", "midpoint"):
        fit = identify(iiwa, [filtered_samples(t, Q, V, T, pairing=pairing)], ("payload",))
        payload = fit.payload_summary()
        assert payload["mass"] == pytest.approx(3.0, rel=1e-3)
        inertia[pairing] = np.max(np.diag(np.array(payload["inertia"])))
    assert inertia["start"] < 1e-5 < 1e-4 < inertia["midpoint"], inertia
    with pytest.raises(TorqueControlError, match="pairing: unknown 'end'"):
        filtered_samples(t, Q, V, T, pairing="end")
