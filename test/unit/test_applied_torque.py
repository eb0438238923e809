"""The adaptive laws learn from the torque the actuators applied, not from their command.

The prediction error eps_p = Y_p pi^ - tau_p (`laws._prediction_error.PredictionError`) is Y_p pi~
only when tau_p caused the measured acceleration. Where the actuators clip the command,
that is the applied torque (`observe_applied`, called by the harness and by the
controller after its last stage). With the exact model and one clipped step, eps_p is then
the estimate's one-step change alone; with the command it is the clipped amount.
"""

import numpy as np
import pytest

from torque_control.controller import Controller
from torque_control.model import RobotModel
from torque_control.trajectories import hold
from torque_control_sim.plant import PyBulletPlant

LIMIT = 2.0  # [N m]: far below what the posture and the error below ask for
DT = 1e-3


def two_steps(law_name: str, observe: bool) -> tuple[float, float]:
    """(||eps_p|| at the second step, how far the first command was clipped [N m])."""
    model = RobotModel.from_urdf("iiwa")
    limits = np.full(model.n, LIMIT)
    plant = PyBulletPlant(model, DT, limits)
    q0 = 0.3 * (model.limits.upper + model.limits.lower) + 0.1
    plant.reset(q0, np.zeros(model.n))
    controller = Controller(model, {"controller_type": law_name, "torque_limits": [LIMIT],
                                    f"{law_name}.prediction_rate": 50.0})
    controller.set_trajectory(hold(q0 + 0.2, 10.0))
    law = controller.switch.law
    if not observe:
        law.observe_applied = lambda tau: None
    t, q, v = plant.state()
    raw = law.compute(t, q, v, *controller.trajectory.sample(t))  # what the law asks for
    law.reset()
    tau = controller.compute(int(round(t * 1e9)), q, v)
    plant.step(tau)
    t, q, v = plant.state()
    controller.compute(int(round(t * 1e9)), q, v)
    plant.close()
    return law.prediction.norm, float(np.max(np.abs(raw) - LIMIT))


@pytest.mark.parametrize("law", ["adaptive_inverse_dynamics", "passivity_adaptive"])
def test_the_prediction_error_is_taken_against_the_applied_torque(law):
    applied, clipped = two_steps(law, observe=True)
    commanded, _ = two_steps(law, observe=False)
    assert clipped > 10.0  # the first command was clipped by more than 10 N m
    assert applied < 1e-3 * clipped, (applied, clipped)
    assert commanded > 0.1 * clipped, (commanded, clipped)
