"""The measurements of docs/claims.md other than the law runs (`claims.run_case`): PD +
gravity at a set point, each law's Lyapunov function along a run, the torque's chattering,
and pinocchio's inverse dynamics against PyBullet's. `robot_path` names an arm of the claims
as `build_scenario` takes it."""

from __future__ import annotations

import tempfile

import numpy as np
import arms
import vendor_arms

DURATION = 10.0         # [s] every law run of the claims
HIGH_FREQUENCY = 100.0  # [Hz] chattering: the torque spectrum above this


def robot_path(arm: str, directory: str):
    """A path or name `build_scenario` takes; a vendor's arm as a model (its grippers locked)."""
    if arm in vendor_arms.ARMS:
        return vendor_arms.model(arm)
    return arm if arm in ("iiwa", "panda") else arms.write_arm(directory, arm)


SET_POINT_TIME = 5.0     # [s]
SET_POINT_OFFSET = 0.1   # [rad or m] start this far (per joint, seeded signs) from q_d
SET_POINT_ERROR = 1e-4   # final ||e|| of PD + gravity with an exact gravity model


def run_set_point(arm: str, scenario_name: str) -> dict:
    """PD + gravity (default gains) holding the motion's centre from an offset start."""
    from torque_control.design import default_gains
    from torque_control.laws import make_law
    from torque_control.trajectories import standard_sinusoid
    from torque_control_sim.scenarios import build_scenario

    with tempfile.TemporaryDirectory() as tmp:
        scenario = build_scenario(scenario_name, robot_path(arm, tmp))
    model = scenario.nominal
    law = make_law("pd_gravity", model, default_gains(model, "pd_gravity", scenario.uncertainty))
    target = standard_sinusoid(model).q0
    signs = np.random.default_rng(0).choice([-1.0, 1.0], model.n)
    plant = scenario.make_plant()
    plant.reset(np.clip(target + SET_POINT_OFFSET * signs, model.limits.lower,
                        model.limits.upper), np.zeros(model.n))
    zero = np.zeros(model.n)
    try:
        for _ in range(int(round(SET_POINT_TIME / plant.dt))):
            t, q, v = plant.state()
            plant.step(law.compute(t, q, v, target, zero, zero))
        _, q, _ = plant.state()
    finally:
        plant.close()
    g_error = scenario.truth.gravity(target) - model.gravity(target)
    return {"final": float(np.linalg.norm(target - q)),
            "g_error": float(np.linalg.norm(g_error))}


LYAPUNOV_TIME = 2.0       # [s]
LYAPUNOV_OFFSET = 0.05    # [rad or m] uniform start offset per joint (seed 1)


def run_lyapunov(arm: str, law_name: str) -> dict:
    """V along an exact-model run of the standard motion from an offset start (the laws'
    default gains): its largest one-step rise and its end, relative to V_0."""
    from torque_control.laws import make_law
    from torque_control.trajectories import standard_sinusoid
    from torque_control_sim.scenarios import build_scenario

    with tempfile.TemporaryDirectory() as tmp:
        scenario = build_scenario("nominal", robot_path(arm, tmp))
    model = scenario.nominal
    law = make_law(law_name, model)
    trajectory = standard_sinusoid(model, DURATION)
    q0, v0, _ = trajectory.sample(0.0)
    offset = np.random.default_rng(1).uniform(-LYAPUNOV_OFFSET, LYAPUNOV_OFFSET, model.n)
    plant = scenario.make_plant()
    plant.reset(np.clip(q0 + offset, model.limits.lower, model.limits.upper), v0)
    V = []
    try:
        for _ in range(int(round(LYAPUNOV_TIME / plant.dt))):
            t, q, v = plant.state()
            plant.step(law.compute(t, q, v, *trajectory.sample(t)))
            V.append(law.lyapunov())
    finally:
        plant.close()
    V = np.array(V)
    return {"rise": float(np.max(np.diff(V)) / V[0]), "end": float(V[-1] / V[0])}


def chattering(tau: np.ndarray, dt: float) -> dict:
    """Total variation per second sum_k ||tau_k+1 - tau_k||_1 / T [N m/s] and the RMS of the
    torque's spectrum above HIGH_FREQUENCY (per joint FFT, summed over joints) [N m].

    The FFT is taken of the torque minus the line through its end points, times a Hann
    window (RMS-normalized): a run is not periodic, and the jump between its ends would
    otherwise leak into every frequency (0.05 N m above 100 Hz on the smooth exact-model
    Panda run)."""
    tv = float(np.sum(np.abs(np.diff(tau, axis=0))) / (len(tau) * dt))
    s = np.linspace(0.0, 1.0, len(tau))[:, None]
    window = np.hanning(len(tau))[:, None]
    flat = (tau - tau[0] - s * (tau[-1] - tau[0])) * window / np.sqrt(np.mean(window ** 2))
    spectrum = np.fft.rfft(flat, axis=0)
    freq = np.fft.rfftfreq(len(tau), dt)
    high = spectrum.copy()
    high[freq <= HIGH_FREQUENCY] = 0.0
    hp = np.fft.irfft(high, n=len(tau), axis=0)
    return {"tv": tv, "hf_rms": float(np.sqrt(np.mean(np.sum(hp ** 2, axis=1))))}


def id_check(arm: str) -> float:
    """max |tau_pinocchio - tau_pybullet| [N m] of inverse dynamics at 20 random states."""
    import pybullet as p
    from torque_control.model import RobotModel
    from torque_control_sim.plant import PyBulletPlant

    with tempfile.TemporaryDirectory() as tmp:
        model = RobotModel.from_urdf(robot_path(arm, tmp))
        plant = PyBulletPlant(model)
        rng = np.random.default_rng(0)
        worst = 0.0
        for _ in range(20):
            q = rng.uniform(model.limits.lower, model.limits.upper)
            v, a = rng.uniform(-1, 1, model.n), rng.uniform(-3, 3, model.n)
            tau = p.calculateInverseDynamics(plant.body, q.tolist(), v.tolist(), a.tolist(),
                                             physicsClientId=plant.client)
            worst = max(worst, float(np.max(np.abs(np.array(tau)
                                                    - model.inverse_dynamics(q, v, a)))))
        plant.close()
    return worst
