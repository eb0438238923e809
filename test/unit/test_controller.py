"""The ROS-free controller core the node and the offline replay share: blending on a change,
all-or-nothing validation, the trajectory's start, and equality with the harness."""

import copy

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control.controller import Controller
from torque_control.errors import GainError, TorqueControlError
from torque_control.laws import make_law
from torque_control.model import RobotModel
from torque_control.trajectories import hold
from torque_control_sim.experiment import prepare_run
from torque_control_sim.scenarios import build_scenario

MS = 1_000_000  # [ns]


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


def settings(model, **values):
    return {"torque_limits": model.limits.effort.tolist(), **values}


def off_target(model):
    q_d = model.neutral() + 0.1
    return q_d, q_d - 0.05, np.full(model.n, 0.2)


def test_a_law_switch_blends_over_blend_time(model):
    q_d, q, v = off_target(model)
    c = Controller(model, settings(model, controller_type="pd_gravity", blend_time=0.01))
    c.set_trajectory(hold(q_d, 1.0), 0)
    before = c.compute(0, q, v)
    assert c.apply({"controller_type": "computed_torque"}) is True
    assert c.blending and c.settings.controller_type == "computed_torque"
    target = make_law("computed_torque", model).compute(0.0, q, v, q_d, 0 * q, 0 * q)
    gap = target - before
    for k in range(1, 11):  # linear blend from the last step's time: s = k dt / T
        tau = c.compute(k * MS, q, v)
        s = k * 1e-3 / 0.01
        assert_allclose(tau, before + s * gap, rtol=0, atol=1e-9 * np.max(np.abs(gap)))
    assert not c.blending and c.law_state()["blend_weight"] == 1.0
    assert_allclose(c.compute(11 * MS, q, v), target, rtol=0, atol=1e-9)
    assert c.apply({"state_timeout": 1.0}) is False  # not a setting of the core: no blend


def test_an_invalid_change_is_rejected_and_changes_nothing(model):
    q_d, q, v = off_target(model)
    c = Controller(model, settings(model))
    c.set_trajectory(hold(q_d, 1.0), 0)
    c.compute(0, q, v)
    values, settings_, law, qp = dict(c.values), c.settings, c.switch.law, c.qp
    for change, reason in (
            ({"controller_type": "passivity", "passivity.kp": [-5.0] * 7},
             "passivity.kp: must be > 0"),
            ({"torque_qp.enabled": True, "torque_qp.solver": "simplex"},
             "torque_qp.solver: unknown"),
            ({"controller_type": "magic"}, "unknown controller 'magic'"),
            ({"blend_time": 0.0}, "blend_time")):
        with pytest.raises(TorqueControlError, match=reason):
            c.apply(change)
        with pytest.raises(TorqueControlError, match=reason):
            c.validate(change)
    with pytest.raises(GainError):
        c.apply({"computed_torque.kv": [1.0, 2.0, 3.0]})
    assert c.values == values and c.settings is settings_
    assert c.switch.law is law and c.qp is qp and not c.blending


def test_the_trajectory_starts_at_the_first_state_or_its_stamp(model):
    q0 = model.neutral()
    trajectory = prepare_run("pd_gravity", build_scenario("nominal", model), 2.0).trajectory
    c = Controller(model, settings(model))
    with pytest.raises(TorqueControlError, match="no trajectory"):
        c.compute(0, q0, 0 * q0)
    for start in (0, None):  # from the next state
        c.set_trajectory(trajectory, start)
        assert c.start_ns is None
        c.compute(5_000 * MS, q0, 0 * q0)
        assert c.start_ns == 5_000 * MS
        for got, want in zip(c.reference, trajectory.sample(0.0)):
            assert_allclose(got, want, rtol=0, atol=0)
        c.compute(5_250 * MS, q0, 0 * q0)
        for got, want in zip(c.reference, trajectory.sample(0.25)):
            assert_allclose(got, want, rtol=0, atol=1e-12)
        q_d, v_d, _ = c.reference
        assert_allclose(c.error, np.concatenate([q_d - q0, v_d]), rtol=0, atol=0)
    c.set_trajectory(trajectory, 4_000 * MS)  # from its stamp
    c.compute(5_000 * MS, q0, 0 * q0)
    for got, want in zip(c.reference, trajectory.sample(1.0)):
        assert_allclose(got, want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("law, scenario, qp", [("passivity_adaptive", "payload", None),
                                               ("computed_torque", "saturation", "mass_inverse")])
def test_it_reproduces_the_harness(law, scenario, qp):
    run = prepare_run(law, build_scenario(scenario), 0.3, torque_qp=qp)
    model = run.scenario.nominal
    values = {f"{law}.{s.name}": getattr(run.law.gains, s.name)
              for s in run.law.gains.field_specs()}
    values.update({"controller_type": law, "torque_limits": run.scenario.torque_limits,
                   "torque_qp.enabled": qp is not None})
    if qp is not None:
        values.update({"torque_qp.weighting": qp, "torque_qp.solver": "dual"})
    c = Controller(model, values)
    c.set_trajectory(run.trajectory, None)
    result = run.simulate()
    run.close()
    assert c.pi_hat is not None if law.endswith("adaptive") else c.pi_hat is None
    for k, t in enumerate(result.t):
        tau = c.compute(int(round(t * 1e9)), result.q[k], result.v[k])
        assert_allclose(tau, result.tau_cmd[k], rtol=0, atol=1e-9)
        assert_allclose(c.reference[0], result.q_d[k], rtol=0, atol=1e-12)
    assert (c.qp is None) == (qp is None)
    if qp is not None:
        assert c.qp.steps == len(result.t)  # every torque went through the QP
    copy.deepcopy(c)  # the replay tries a change on a copy


def test_restart_clock_after_a_pause_goes_on_as_if_there_was_none(model):
    """A pause in stepping (the node deactivated) with a 5 s stamp jump: refused as a jump
    unless the clock restarts; after `restart_clock` the adaptive law's time goes on by one
    control period, so the torque is the one of a controller that saw no pause (hold: the
    reference does not depend on time)."""
    q_d, q, v = off_target(model)
    paused, steady = (Controller(model, settings(model, controller_type="passivity_adaptive"))
                      for _ in range(2))
    for c in (paused, steady):
        c.set_trajectory(hold(q_d, 60.0), 0)
        for k in range(1, 11):
            c.compute(k * MS, q + 1e-3 * k, v)
    with pytest.raises(TorqueControlError, match="jumps"):
        paused.compute(5_011 * MS, q, v)
    paused.restart_clock()
    assert_allclose(paused.compute(5_011 * MS, q, v), steady.compute(11 * MS, q, v),
                    rtol=0, atol=1e-9)
    assert_allclose(paused.pi_hat, steady.pi_hat, rtol=0, atol=1e-12)


def test_a_restarted_lockstep_plant_is_answered_again_without_restart_clock(model):
    """The lockstep plant restarted at sim time 0 re-sends its first state until answered:
    RECOVERY_STATES re-sends make it the new clock (no lifecycle restart). The guard's
    candidates are part of the state: a snapshot taken among them restores the count."""
    from torque_control.state_guard import RECOVERY_STATES, StateRejected
    q_d, q, v = off_target(model)
    c = Controller(model, settings(model, controller_type="passivity_adaptive"))
    c.set_trajectory(hold(q_d, 60.0), 0)
    for k in range(1, 101):
        c.compute(k * MS, q, v)
    with pytest.raises(StateRejected, match="1 of"):
        c.compute(0, q, v)
    saved = c.snapshot()
    for _ in range(2):
        for i in range(2, RECOVERY_STATES):
            with pytest.raises(StateRejected, match=f"{i} of {RECOVERY_STATES}"):
                c.compute(0, q, v)
        c.restore(saved)
    for _ in range(2, RECOVERY_STATES):
        with pytest.raises(StateRejected):
            c.compute(0, q, v)
    tau = c.compute(0, q, v)
    assert np.all(np.isfinite(tau)) and c.events["clock restarts"] == 1
    assert c._t_law == pytest.approx(0.101, abs=1e-12)  # one period on, not back to 0
    c.compute(MS, q, v)  # the new clock goes on
