"""The controller's limits: gains the sampled loop cannot hold are refused (gain_limits, checked
against the closed loop's eigenvalues), bools are not numbers, and the last stage keeps every
command within torque_limits and, when set, within the torque-rate limit."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control.controller import Controller
from torque_control.validated_settings import controller_settings
from torque_control.design import default_values
from torque_control.errors import GainError, TorqueControlError
from torque_control.gain_limits import GainLimits
from torque_control.laws import gains_class, law_names
from torque_control.model import RobotModel
from torque_control.trajectories import hold

MS = 1_000_000  # [ns]
T = 1e-3


@pytest.fixture(scope="module", params=["iiwa", "panda"])
def model(request):
    return RobotModel.from_urdf(request.param)


def values(model, **more):
    """Settings as the node declares them: the gains designed from the model."""
    if id(model) not in _DESIGNED:
        _DESIGNED[id(model)] = default_values(model)
    return {**_DESIGNED[id(model)], "torque_limits": model.limits.effort.tolist(), **more}


_DESIGNED: dict = {}  # id(model) -> its designed gains (the module's two models)


def spectral_radius(kp, kv, exact_hold: bool) -> float:
    """Closed loop of e'' = u = -kp e - kv e' sampled at T: the hold integrated exactly, or
    semi-implicit Euler (v += T u, q += T v)."""
    A = np.array([[1.0, T], [0.0, 1.0]])
    B = np.array([T * T / 2, T]) if exact_hold else np.array([T * T, T])
    return float(np.max(np.abs(np.linalg.eigvals(A - np.outer(B, [kp, kv])))))


@given(st.floats(1.0, 5e6), st.floats(0.1, 3e3))
def test_the_stability_conditions_are_the_eigenvalues_of_the_sampled_loop(kp, kv):
    limits = GainLimits(T, np.ones(1))
    gains = gains_class("computed_torque")(kp=kp, kv=kv)
    stable = max(spectral_radius(kp, kv, True), spectral_radius(kp, kv, False)) < 1.0 - 1e-9
    unstable = max(spectral_radius(kp, kv, True), spectral_radius(kp, kv, False)) > 1.0 + 1e-9
    try:
        limits.check("computed_torque", None, gains, 1)
        refused = False
    except GainError:
        refused = True
    assert not (stable and refused) and not (unstable and not refused)


def test_every_default_gain_set_is_accepted(model):
    controller_settings(values(model), model.n, GainLimits.from_model(model, T))


@pytest.mark.parametrize("law", law_names())
@pytest.mark.parametrize("kp", [1e300, 1e6])
def test_stiff_gains_are_refused_with_the_reason(model, law, kp):
    c = Controller(model, values(model, controller_type=law))
    with pytest.raises(GainError, match=f"{law}.kp/kv: joint .* unstable .* stable needs"):
        c.apply({f"{law}.kp": kp})
    assert c.settings.controller_type == law and not c.blending


def test_the_bound_follows_the_period(model):
    law = "computed_torque"
    kp = 1e5  # kp' T < 2 kv' needs kv > 50 at 1 kHz and kv > 5 at 10 kHz
    with pytest.raises(GainError, match="T = 0.001 s"):
        controller_settings(values(model, **{f"{law}.kp": kp}), model.n,
                            GainLimits.from_model(model, T))
    controller_settings(values(model, **{f"{law}.kp": kp, "control_period": 1e-4}), model.n,
                        GainLimits.from_model(model, T))


@pytest.mark.parametrize("bad", [True, False, [True] * 7, np.array([True] * 7),
                                 [1.0] * 6 + [True], np.bool_(True)])
def test_bools_are_not_numbers(model, bad):
    for key in ("pd_gravity.kp", "torque_limits", "torque_rate_limit",
                "state_guard.position_margin"):
        with pytest.raises(TorqueControlError, match=f"{key}: must be a number"):
            controller_settings(values(model, **{key: bad}), model.n)


def far_off(model):
    q_d = 0.5 * (model.limits.upper + model.limits.lower)
    return q_d, q_d + 0.4 * (model.limits.upper - q_d), np.zeros(model.n)


@pytest.mark.parametrize("law", law_names())
def test_no_command_exceeds_the_torque_limits(model, law):
    q_d, q, v = far_off(model)
    limits = 0.05 * model.limits.effort
    c = Controller(model, values(model, controller_type=law, torque_limits=limits.tolist()))
    c.set_trajectory(hold(q_d, 1.0), 0)
    for k in range(50):
        tau = c.compute(k * MS, q, v + 0.5 * np.sin(k))
        assert np.all(np.abs(tau) <= limits)
    assert c.events["clipped"] > 0 and c.saturated  # counted as saturation


def test_the_torque_rate_limit_bounds_every_step_but_not_the_first(model):
    q_d, q, v = far_off(model)
    rate = 1000.0  # [N m/s], libfranka's
    c = Controller(model, values(model, controller_type="computed_torque",
                                 torque_rate_limit=rate))
    free = Controller(model, values(model, controller_type="computed_torque"))
    for ctrl in (c, free):
        ctrl.set_trajectory(hold(q_d, 1.0), 0)
    first = c.compute(0, q, v)
    assert_allclose(first, free.compute(0, q, v), rtol=0, atol=0)
    previous, stamps = first, [1, 2, 5, 6]  # [ms]: a late state may change by more
    last_ms = 0
    for ms in stamps:
        tau = c.compute(ms * MS, q_d, 0 * v)  # the law jumps: the rate limit must act
        assert np.all(np.abs(tau - previous) <= rate * (ms - last_ms) * 1e-3 * (1 + 1e-12))
        previous, last_ms = tau, ms
    assert c.events["rate limited"] == len(stamps)
    with pytest.raises(TorqueControlError, match="torque_rate_limit: must be >= 0"):
        c.apply({"torque_rate_limit": -1.0})


def test_no_gain_set_the_scenarios_design_is_refused():
    from torque_control.errors import GainError as DesignRefused
    from torque_control.laws import law_class
    from torque_control_sim.experiment import prepare_run
    from torque_control_sim.scenarios import build_scenario, scenario_names

    checked = 0
    for name in scenario_names():
        scenario = build_scenario(name, RobotModel.from_urdf("iiwa"))
        limits = GainLimits.from_model(scenario.nominal, T)
        for law in law_names():
            try:
                run = prepare_run(law, scenario, 0.01)
            except DesignRefused:  # e.g. alpha >= 1: the design itself refuses
                continue
            limits.check(law, law_class(law), run.law.gains, scenario.nominal.n)
            run.close()
            checked += 1
    assert checked >= len(law_names()) * len(scenario_names()) - len(scenario_names())
