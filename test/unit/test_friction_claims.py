"""Friction in closed loop (issue 23 items 1 and 4): the `friction` scenario, 5 s on the real
PyBullet plant. E0 = computed torque without a friction model.
- computed torque told the true friction (`friction.*`) tracks within 2x its nominal RMS;
- the robust laws told only the friction's size (`uncertainty.viscous/coulomb`) reach E0/10;
- the adaptive laws told only its size end (final 20 %) below E0/10: they learn it."""

import numpy as np
import pytest

from torque_control.friction import JointFriction
from torque_control_sim.experiment import prepare_run
from torque_control_sim.scenarios import build_scenario

DURATION = 5.0  # [s]
ARMS = ("iiwa", "panda")


def _rms(law: str, scenario, friction=None):
    run = prepare_run(law, scenario, DURATION, friction=friction)
    try:
        return run.simulate().metrics
    finally:
        run.close()


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    scenario = build_scenario("friction", request.param)
    truth = scenario.friction
    return dict(name=request.param, scenario=scenario,
                truth=JointFriction(scenario.nominal.n, truth.viscous, truth.coulomb,
                                    truth.smoothing_velocity),
                e0=_rms("computed_torque", scenario).rms_error)


def test_computed_torque_with_the_true_friction_tracks_as_on_nominal(arm):
    nominal = _rms("computed_torque", build_scenario("nominal", arm["name"])).rms_error
    told = _rms("computed_torque", arm["scenario"], arm["truth"]).rms_error
    assert told <= 2.0 * nominal, (arm["name"], told, nominal)
    assert arm["e0"] > 10.0 * told  # the friction mattered


@pytest.mark.parametrize("law", ["robust_inverse_dynamics", "passivity_robust"])
def test_robust_laws_told_the_friction_error_reach_a_tenth_of_e0(arm, law):
    rms = _rms(law, arm["scenario"]).rms_error
    assert rms < arm["e0"] / 10.0, (arm["name"], law, rms, arm["e0"])


@pytest.mark.parametrize("law", ["adaptive_inverse_dynamics", "passivity_adaptive"])
def test_adaptive_laws_learn_the_friction(arm, law):
    metrics = _rms(law, arm["scenario"])
    assert metrics.final_rms_error < arm["e0"] / 10.0, (arm["name"], law,
                                                        metrics.final_rms_error, arm["e0"])
    assert np.isfinite(metrics.rms_error)
