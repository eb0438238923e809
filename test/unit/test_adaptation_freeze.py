"""The adaptive laws learn only where their model holds (`laws._adaptive`).

- The tracking gradient assumes the law's own torque made the tracking error: on a step whose
  command the actuators clipped (or the QP, the rate limit or a blend changed) it is frozen.
- The prediction error eps_p = Y_p pi^ - tau_p is Y_p pi~ only where no joint is on a stop:
  there the stop's constraint torque is in the measured acceleration and in no Y pi.

Both run on the real PyBullet plant.
"""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from torque_control import design
from torque_control.controller import Controller
from torque_control.laws import make_law
from torque_control.model import RobotModel
from torque_control.trajectories import hold
from torque_control_sim.plant import PyBulletPlant
from torque_control_sim.scenarios import build_scenario
from torque_control_sim.experiment import prepare_run

ADAPTIVE = ["adaptive_inverse_dynamics", "passivity_adaptive"]
DT = 1e-3
STEPS = 50


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


def tracking_only_run(model, law_name: str, limit: float) -> tuple[np.ndarray, int, int]:
    """(pi^ after STEPS closed-loop steps towards a set point 0.2 rad away, steps clipped,
    steps frozen as the law reports them), the prediction-error term off: only the tracking
    gradient moves pi^."""
    plant = PyBulletPlant(model, DT, np.full(model.n, limit))
    q0 = model.neutral() + 0.1
    plant.reset(q0, np.zeros(model.n))
    controller = Controller(model, {"controller_type": law_name, "torque_limits": [limit],
                                    f"{law_name}.prediction_rate": 0.0})
    controller.set_trajectory(hold(q0 + 0.2, 10.0))
    try:
        for _ in range(STEPS):
            t, q, v = plant.state()
            plant.step(controller.compute(int(round(t * 1e9)), q, v))
    finally:
        plant.close()
    law = controller.switch.law
    return (law.pi_hat.copy(), controller.events["clipped"],
            law.describe()["adaptation frozen steps (total)"])


@pytest.mark.parametrize("law", ADAPTIVE)
def test_the_tracking_gradient_is_frozen_where_the_command_was_clipped(model, law):
    pi_clipped, clipped, frozen_clipped = tracking_only_run(model, law, limit=2.0)
    pi_free, not_clipped, frozen_free = tracking_only_run(model, law, limit=1e4)
    assert clipped == STEPS and not_clipped == 0
    assert frozen_clipped == STEPS and frozen_free == 0  # what /diagnostics reports
    assert_array_equal(pi_clipped, model.pi)  # every command clipped: pi^ never moved
    assert np.abs(pi_free - model.pi).max() > 1e-6  # the same law adapts where applied


def against_the_stop(law_name: str, model, truth, at_stop: bool) -> np.ndarray:
    """pi^ after STEPS steps of the law fed the real plant's states while joint 3 is pushed
    (gravity + 20 N m) into its upper stop (or held 0.3 rad below it), the law's model
    `model`, the plant's `truth`."""
    law = make_law(law_name, model, design.default_gains(model, law_name))
    plant = PyBulletPlant(truth, DT)
    j = 3
    q0 = truth.neutral()
    q0[j] = truth.limits.upper[j] - (1e-4 if at_stop else 0.3)
    plant.reset(q0, np.zeros(truth.n))
    push = np.zeros(truth.n)
    push[j] = 20.0 if at_stop else 0.0
    try:
        for _ in range(STEPS):
            t, q, v = plant.state()
            law.compute(t, q, v, q0, np.zeros(truth.n), np.zeros(truth.n))
            applied = truth.gravity(q) + push
            plant.step(applied)
            law.observe_applied(applied)
            if at_stop:
                assert law.prediction.at_stop(q)
    finally:
        plant.close()
    return law.pi_hat.copy()


@pytest.mark.parametrize("law", ADAPTIVE)
def test_states_on_a_joint_stop_do_not_move_the_estimate(model, law):
    wrong = model.with_inertia_scale(1.2)  # the law's model: 20 % too heavy
    off_stop = against_the_stop(law, wrong, model, at_stop=False)
    assert np.abs(off_stop - wrong.pi).max() > 1e-4  # the prediction error learns there
    on_stop = against_the_stop(law, wrong, model, at_stop=True)
    assert_array_equal(on_stop, wrong.pi)


@pytest.mark.parametrize("law", ADAPTIVE)
def test_the_estimate_does_not_wind_up_under_saturation(law):
    """The saturation scenario (exact model, limits below what the motion needs on two
    joints): pi^ ends within 15 % of the box width of the truth on average (adaptive ID:
    0.117 measured), 20 % for passivity adaptive, which adapts 4x faster (its 2 w: 0.170,
    9 % of the entries at the box's edge; 0.064 and 4 % at 0.5 w); 0.24-0.41 before the
    freeze, with entries at the box's edge."""
    scenario = build_scenario("saturation")
    run = prepare_run(law, scenario, 10.0)
    try:
        result = run.simulate()
    finally:
        run.close()
    estimate = run.law.estimate
    width = estimate.upper - estimate.lower
    used = width > 0
    error = np.abs(result.signals["pi_hat"][-1] - scenario.nominal.pi)[used] / width[used]
    assert result.metrics.saturation_time > 1.0
    assert estimate.frozen > 1000
    assert error.mean() < {"passivity_adaptive": 0.20}.get(law, 0.15), error.mean()
