"""The PyBullet plant is the rigid-body model: same inverse dynamics, same one-step motion."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control_sim.effects import Friction, MeasurementNoise, TorquePulses
from torque_control_sim.plant import PyBulletPlant

DT = 1e-3


@pytest.fixture(scope="module", params=["iiwa", "panda"])
def model_and_plant(request):
    model = RobotModel.from_urdf(request.param)
    with PyBulletPlant(model, DT) as plant:
        yield model, plant


def _random_state(model, rng):
    q = rng.uniform(model.limits.lower, model.limits.upper)
    return q, rng.uniform(-2.0, 2.0, model.n), rng.uniform(-5.0, 5.0, model.n)


def _predicted_step(model, q, v, tau):
    """Semi-implicit Euler of M a + C v + g = tau: v+ = v + dt a, q+ = q + dt v+."""
    a = np.linalg.solve(model.mass_matrix(q), tau - model.coriolis_matrix(q, v) @ v
                        - model.gravity(q))
    v_next = v + DT * a
    return q + DT * v_next, v_next


def test_inverse_dynamics_equals_pinocchio(model_and_plant):
    model, plant = model_and_plant
    rng = np.random.default_rng(7)
    assert len(plant.inverse_dynamics(*_random_state(model, rng))) == model.n  # fingers fixed
    for _ in range(20):
        q, v, a = _random_state(model, rng)
        assert_allclose(plant.inverse_dynamics(q, v, a), model.inverse_dynamics(q, v, a),
                        rtol=0, atol=1e-9)


def test_zero_torque_falls_as_the_model_predicts(model_and_plant):
    model, plant = model_and_plant
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v, _ = _random_state(model, rng)
        plant.reset(q, v)
        plant.step(np.zeros(model.n))
        t, q1, v1 = plant.state()
        q_pred, v_pred = _predicted_step(model, q, v, np.zeros(model.n))
        assert t == DT
        assert np.max(np.abs(v_pred - v)) > 1e-3  # the step moves: the check means something
        assert_allclose(v1, v_pred, rtol=0, atol=1e-9)
        assert_allclose(q1, q_pred, rtol=0, atol=1e-9)


def test_torque_limits_clip_the_command():
    model = RobotModel.from_urdf("iiwa")
    limits = np.array([50.0, 40.0, 30.0, 20.0, 10.0, 5.0, 1.0])
    with PyBulletPlant(model, DT, torque_limits=limits) as plant:
        q = model.neutral() + 0.3
        plant.reset(q, np.zeros(model.n))
        command = np.array([1e3, -1e3, 10.0, -1e3, 1e3, 0.0, -2.0])
        plant.step(command)
        assert_allclose(plant.applied_torque, np.clip(command, -limits, limits))
        _, q1, v1 = plant.state()
        assert_allclose(v1, _predicted_step(model, q, np.zeros(7), plant.applied_torque)[1],
                        atol=1e-9)


def test_friction_and_disturbance_are_added_to_the_actuator_torque():
    model = RobotModel.from_urdf("iiwa")
    friction = Friction(viscous=2.0, coulomb=3.0)
    pulses = TorquePulses(model.n, magnitude=5.0, seed=1, mean_gap=0.01, width=0.05)
    q, v = model.neutral() + 0.2, np.linspace(-1.0, 1.0, model.n)
    with PyBulletPlant(model, DT, friction=friction, disturbance=pulses) as plant:
        plant.reset(q, v)
        while not np.any(pulses.torque(plant.time)):  # move on to a step inside a pulse
            plant.step(model.gravity(plant.state()[1]))
        t, q, v = plant.state()
        plant.step(np.zeros(model.n))
        extra = -(2.0 * v + 3.0 * np.tanh(v / 0.01)) + pulses.torque(t)
        assert_allclose(plant.unmodelled_torque, extra)
        assert_allclose(plant.state()[2], _predicted_step(model, q, v, extra)[1], atol=1e-9)


def test_pulse_schedule_is_seeded():
    a, b, c = (TorquePulses(7, 10.0, seed=s) for s in (4, 4, 5))
    assert_allclose(a.starts, b.starts)
    assert_allclose(a.torques, b.torques)
    assert not np.allclose(a.starts[:5], c.starts[:5])
    assert np.all(np.abs(a.torques) <= 10.0)
    assert np.all(np.diff(a.starts) > a.width)  # pulses never overlap


def test_several_plants_per_process_are_independent():
    model = RobotModel.from_urdf("iiwa")
    with PyBulletPlant(model, DT) as first, PyBulletPlant(model, DT) as second:
        assert first.client != second.client
        q = model.neutral() + 0.1
        first.reset(q)
        second.reset(q)
        for _ in range(10):
            first.step(model.gravity(first.state()[1]))
            second.step(np.zeros(model.n))
        assert_allclose(first.state()[1], q, atol=1e-6)  # gravity compensated: stays
        assert np.max(np.abs(second.state()[1] - q)) > 1e-4  # falls


def test_bad_commands_are_rejected():
    model = RobotModel.from_urdf("iiwa")
    with PyBulletPlant(model, DT) as plant:
        with pytest.raises(TorqueControlError, match="7 finite values") as info:
            plant.step(np.full(7, np.nan))
        assert "\n" not in str(info.value)
        with pytest.raises(TorqueControlError, match="7 finite values"):
            plant.reset(np.zeros(6))


def test_fast_joints_are_not_clamped(model_and_plant):
    model, plant = model_and_plant
    q = 0.5 * (model.limits.lower + model.limits.upper)  # clear of the joint stops
    v = np.full(model.n, 150.0)  # above Bullet's 100 rad/s default
    plant.reset(q, v)
    plant.step(np.zeros(model.n))
    assert_allclose(plant.state()[2], _predicted_step(model, q, v, np.zeros(model.n))[1],
                    rtol=1e-9)


def test_measurement_noise_is_on_the_state_only_seeded_and_of_its_size():
    """The measured state carries N(0, std^2) per joint, the same draws after each reset; the
    physics (the true state) is the noise-free plant's."""
    model = RobotModel.from_urdf("iiwa")
    q0 = model.neutral() + 0.1
    quiet = PyBulletPlant(model)
    noisy = PyBulletPlant(model, noise=MeasurementNoise(model.n, 1e-3, 1e-1, seed=4))
    try:
        measured = []
        for plant in (quiet, noisy, noisy):
            plant.reset(q0)
            states = []
            for _ in range(400):
                states.append(plant.state()[1:])
                plant.step(model.gravity(plant._q))  # the true state's gravity: same physics
            measured.append(np.array(states))
        assert_allclose(noisy._q, quiet._q, rtol=0, atol=1e-12)  # physics untouched
        assert_allclose(measured[1], measured[2], rtol=0, atol=0)  # seeded, per reset
        dq = (measured[1] - measured[0])[:, 0]
        dv = (measured[1] - measured[0])[:, 1]
        assert np.std(dq) == pytest.approx(1e-3, rel=0.1)
        assert np.std(dv) == pytest.approx(1e-1, rel=0.1)
    finally:
        quiet.close()
        noisy.close()


@pytest.mark.parametrize("q_std, v_std", [(-1e-3, 0.0), (0.0, float("nan")), (1.0, 0.0),
                                          (0.0, 100.0)])
def test_implausible_measurement_noise_is_refused(q_std, v_std):
    with pytest.raises(TorqueControlError, match="noise: the standard deviation must be"):
        MeasurementNoise(7, q_std, v_std)
