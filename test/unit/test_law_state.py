"""The law state as a copied value: get_state/set_state of every law, snapshot/restore of the
controller (also during a blend, with the torque QP and the rate limit on, across an apply)."""

import copy
import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from torque_control.controller import Controller
from torque_control.laws import law_names, make_law
from torque_control.model import RobotModel
from torque_control.trajectories import hold

MS = 1_000_000  # [ns]
N, M = 30, 20   # steps before the snapshot, steps replayed after it


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


def states(model, count, seed=0):
    """(t, q, v, q_d, v_d, a_d) near a moving reference, fixed seed."""
    rng = np.random.default_rng(seed)
    base = model.neutral() + 0.1
    out = []
    for k in range(count):
        t = k * 1e-3
        q_d = base + 0.2 * np.sin(3.0 * t)
        v_d = 0.6 * np.cos(3.0 * t) * np.ones(model.n)
        a_d = -1.8 * np.sin(3.0 * t) * np.ones(model.n)
        q = q_d - 0.05 + 0.01 * rng.standard_normal(model.n)
        v = v_d + 0.1 * rng.standard_normal(model.n)
        out.append((t, q, v, q_d, v_d, a_d))
    return out


def assert_same(a, b):
    """Equal value for value, through dicts, tuples and lists (arrays bit for bit)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_same(a[key], b[key])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert_same(x, y)
    elif isinstance(a, np.ndarray):
        assert_array_equal(a, b)
    else:
        assert a == b


def run(law, steps):
    return np.array([law.compute(*s) for s in steps])


@pytest.mark.parametrize("name", law_names())
def test_a_law_restored_repeats_its_torques_bit_for_bit(model, name):
    law = make_law(name, model)
    steps = states(model, N + M)
    run(law, steps[:N])
    saved = law.get_state()
    first = run(law, steps[N:])
    law.set_state(saved)
    second = run(law, steps[N:])
    law.set_state(saved)  # a snapshot is used again: still the same
    assert_array_equal(run(law, steps[N:]), first)
    assert_array_equal(second, first)
    if hasattr(law, "estimate"):  # the state matters: a fresh law differs
        assert np.any(first != run(make_law(name, model), steps[N:]))


@pytest.mark.parametrize("name", law_names())
def test_a_law_state_is_a_copy_not_an_alias(model, name):
    law = make_law(name, model)
    steps = states(model, N + M, seed=1)
    run(law, steps[:N])
    saved = law.get_state()
    kept = copy.deepcopy(saved)
    run(law, steps[N:])
    assert_same(saved.values, kept.values)
    assert_same(saved.parts, kept.parts)
    assert saved.values or saved.parts  # every law keeps some state


def test_restoring_a_law_puts_its_gains_back(model):
    law = make_law("passivity_adaptive", model)
    steps = states(model, N + M, seed=2)
    run(law, steps[:N])
    saved = law.get_state()
    first = run(law, steps[N:])
    law.set_state(saved)
    kp = 1.5 * np.broadcast_to(np.asarray(law.gains.kp, float), (model.n,))
    law.set_gains(dataclasses.replace(law.gains, kp=tuple(kp)))
    assert np.any(run(law, steps[N:N + 5]) != first[:5])
    law.set_state(saved)
    assert law.gains is saved.gains
    assert_array_equal(run(law, steps[N:]), first)


def controller(model):
    values = {"torque_limits": (0.3 * model.limits.effort).tolist(),
              "controller_type": "passivity_adaptive", "torque_qp.enabled": True,
              "torque_rate_limit": 2000.0, "blend_time": 0.02}
    c = Controller(model, values)
    c.set_trajectory(hold(model.neutral() + 0.3, 10.0), 0)
    return c


def step_all(c, steps, start):
    return np.array([c.compute((start + k) * MS, q, v) for k, (_, q, v, *_) in
                     enumerate(steps)])


def test_the_controller_restored_mid_blend_repeats_its_torques(model):
    c = controller(model)
    steps = states(model, N + M, seed=3)
    step_all(c, steps[:N - 5], 0)
    c.apply({"controller_type": "adaptive_inverse_dynamics"})  # blends over 20 steps
    step_all(c, steps[N - 5:N], N - 5)
    assert c.blending
    saved = c.snapshot()
    events = dict(c.events)
    first = step_all(c, steps[N:], N)
    assert not c.blending  # the blend ended after the snapshot
    assert c.qp.steps_with_active_limits > 0 and c.events["rate limited"] > events[
        "rate limited"]  # the QP and the rate limit acted on these steps
    c.restore(saved)
    assert c.blending and c.events == events
    # a what-if tried and taken back: a law switch and a gain change
    c.apply({"controller_type": "pd_gravity"})
    step_all(c, steps[N:N + 5], N)
    c.apply({"pd_gravity.kp": 50.0, "torque_qp.enabled": False})
    step_all(c, steps[N + 5:N + 8], N + 5)
    c.restore(saved)
    assert c.settings.controller_type == "adaptive_inverse_dynamics" and c.qp is not None
    assert_array_equal(step_all(c, steps[N:], N), first)
    c.restore(saved)
    assert_array_equal(step_all(c, steps[N:], N), first)


def test_a_controller_snapshot_is_independent_of_later_steps(model):
    c = controller(model)
    steps = states(model, N + M, seed=4)
    step_all(c, steps[:N], 0)
    saved = c.snapshot()
    kept = copy.deepcopy((saved.attributes["_last_tau"], saved.attributes["reference"],
                          saved.events, saved.qp, saved.guard_last_ns))
    kept_laws = copy.deepcopy([(s.values, s.parts) for _, s in saved.switch[5]])
    step_all(c, steps[N:], N)
    assert_same(kept, (saved.attributes["_last_tau"], saved.attributes["reference"],
                       saved.events, saved.qp, saved.guard_last_ns))
    assert_same(kept_laws, [(s.values, s.parts) for _, s in saved.switch[5]])
    assert c.guard.last_ns != saved.guard_last_ns
