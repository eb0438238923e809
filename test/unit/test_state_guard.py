"""Hostile states at the core (`state_guard`, `Controller.compute`): every implausible state is
refused with its reason and changes nothing, so a twin controller that never saw it gives the
same torques afterwards; an estimate that goes bad is put back and the controller keeps
commanding; a non-finite estimate never crosses a switch; every fault is left again."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control.controller import Controller
from torque_control.model import RobotModel
from torque_control.state_guard import StateGuard, StateRejected, default_margin, estimate_ok
from torque_control.trajectories import hold

MS = 1_000_000  # [ns]


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


def q_hold(model):
    return 0.3 * (model.limits.upper + model.limits.lower) + 0.1


def controller(model, law="passivity_adaptive", **values):
    c = Controller(model, {"controller_type": law, "torque_limits": model.limits.effort.tolist(),
                           **values})
    c.set_trajectory(hold(q_hold(model), 10.0), 0)
    return c


def valid_states(model, k0, count, seed=0):
    rng = np.random.default_rng(seed)
    for k in range(k0, k0 + count):
        yield (k * MS, q_hold(model) + rng.uniform(-0.2, 0.2, model.n),
               rng.uniform(-0.5, 0.5, model.n))


def bad_states(model):
    """name -> (stamp offset from the last good one [ns], q, v, the reason's words)."""
    q, v, n = q_hold(model), np.zeros(model.n), model.n
    lim, margin = model.limits, default_margin(model)
    one = np.eye(n)[3]
    return {
        "q = 1e308": (MS, q + 1e308 * one, v, "outside"),
        "v = 1e308": (MS, q, v + 1e308 * one, "exceeds"),
        "q = -1e308": (MS, q - 1e308 * one, v, "outside"),
        "NaN q": (MS, np.where(one > 0, np.nan, q), v, "non-finite"),
        "Inf v": (MS, q, np.where(one > 0, np.inf, v), "non-finite"),
        "q 1e3 rad": (MS, q + 1e3 * one, v, "outside"),
        "q beyond limit + margin": (MS, np.where(one > 0, lim.upper + margin + 1e-6, q), v,
                                    "outside"),
        "v 2.01 x the limit": (MS, q, 2.01 * lim.velocity * one, "exceeds"),
        "stamp repeated": (0, q, v, "does not advance"),
        "stamp backwards": (-5 * MS, q, v, "does not advance"),
        "stamp +1000 s": (1000_000 * MS, q, v, "jumps"),
    }


def test_limits_plus_margin_and_velocity_factor_pass(model):
    guard = StateGuard(model, default_margin(model), 2.0, 1.0)
    lim, margin = model.limits, default_margin(model)
    guard.check(0, lim.upper + margin, 2.0 * lim.velocity)  # on the edge: accepted
    guard.check(MS, lim.lower - margin, -2.0 * lim.velocity)
    guard.check(MS + 1_000_000_000, lim.lower, 0 * lim.velocity)  # exactly max_stamp_jump
    assert guard.last_ns == MS + 1_000_000_000


@pytest.mark.parametrize("stamp", [0, -MS, -1])
def test_zero_and_negative_stamps_after_the_start_are_refused(model, stamp):
    guard = StateGuard(model, default_margin(model), 2.0, 1.0)
    q, v = q_hold(model), np.zeros(model.n)
    if stamp < 0:  # negative is refused even as the first state
        with pytest.raises(StateRejected, match="negative"):
            guard.check(stamp, q, v)
    guard.check(MS, q, v)
    with pytest.raises(StateRejected, match="negative|does not advance"):
        guard.check(stamp, q, v)
    assert guard.last_ns == MS


@pytest.mark.parametrize("law", ["passivity_adaptive", "adaptive_inverse_dynamics",
                                 "computed_torque", "pd_gravity"])
def test_a_refused_state_changes_nothing(model, law):
    """A twin that never saw the bad states commands the same, bit for bit, afterwards."""
    c, twin = controller(model, law), controller(model, law)
    for stamp, q, v in valid_states(model, 0, 20):
        assert_allclose(c.compute(stamp, q, v), twin.compute(stamp, q, v), rtol=0, atol=0)
    last = c.guard.last_ns
    pi_before = None if c.pi_hat is None else c.pi_hat.copy()
    for name, (offset, q, v, words) in bad_states(model).items():
        with pytest.raises(StateRejected, match=words):
            c.compute(last + offset, q, v)
    assert c.events["rejected states"] == len(bad_states(model))
    if pi_before is not None:
        assert np.array_equal(c.pi_hat, pi_before)
    for stamp, q, v in valid_states(model, 20, 50, seed=1):
        tau = c.compute(stamp, q, v)
        assert_allclose(tau, twin.compute(stamp, q, v), rtol=0, atol=0)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= model.limits.effort)
    if c.pi_hat is not None:
        assert estimate_ok(c.switch.law.estimate)


@pytest.mark.parametrize("law", ["passivity_adaptive", "adaptive_inverse_dynamics"])
def test_a_poisoned_estimate_is_put_back_and_the_controller_keeps_commanding(model, law):
    """The estimate's rate made NaN (what Y(q, v) of a 1e308 state did before the guard):
    the next update would make pi^ NaN; it is put back to the last good one instead."""
    c = controller(model, law)
    states = list(valid_states(model, 0, 30))
    for stamp, q, v in states[:10]:
        c.compute(stamp, q, v)
    good = c.pi_hat.copy()
    c.switch.law.estimate.rate[:] = np.nan
    stamp, q, v = states[10]
    tau = c.compute(stamp, q, v)
    assert np.all(np.isfinite(tau)) and np.array_equal(c.pi_hat, good)
    assert c.events["estimate resets"] == 1 and "put back" in c.last_event
    for stamp, q, v in states[11:]:
        assert np.all(np.isfinite(c.compute(stamp, q, v)))
        assert estimate_ok(c.switch.law.estimate)
    assert c.events["estimate resets"] == 1 and c.events["law failures"] == 0


def test_a_non_finite_estimate_never_crosses_a_switch(model):
    c = controller(model, "passivity_adaptive")
    for stamp, q, v in valid_states(model, 0, 5):
        c.compute(stamp, q, v)
    c.switch.law.estimate.pi_hat[:] = np.nan  # however it got there
    for changes in ({"controller_type": "adaptive_inverse_dynamics"},
                    {"controller_type": "passivity_adaptive", "passivity_adaptive.kv": 1.1}):
        c.apply(changes)
        assert np.all(np.isfinite(c.pi_hat))
    for stamp, q, v in valid_states(model, 5, 100):
        assert np.all(np.isfinite(c.compute(stamp, q, v)))
        assert all(np.all(np.isfinite(law.pi_hat)) for law in c.switch.laws()
                   if hasattr(law, "pi_hat"))
    assert not c.blending


def test_a_blend_finishes_across_a_new_state_clock(model):
    """A new trajectory may come with a new clock (a restarted plant): the laws' time goes on
    by one control period, so a blend neither waits for the old time nor jumps."""
    c = controller(model, "pd_gravity", blend_time=0.01)
    for stamp, q, v in valid_states(model, 5000, 5):
        c.compute(stamp, q, v)
    c.apply({"controller_type": "computed_torque"})
    c.compute(5005 * MS, q, v)
    c.set_trajectory(hold(q_hold(model), 10.0), 0)
    weights = []
    for stamp, q, v in valid_states(model, 1, 10):  # back to t = 1 ms
        c.compute(stamp, q, v)
        weights.append(c.law_state()["blend_weight"])
    assert_allclose(weights[:7], 0.1 * np.arange(2, 9), rtol=0, atol=1e-9)  # on, step by step
    assert weights[-1] == 1.0 and not c.blending


def test_a_stamp_jump_is_left_by_states_on_the_clock_or_by_a_new_trajectory(model):
    c = controller(model, "pd_gravity")
    c.compute(10 * MS, q_hold(model), np.zeros(model.n))
    with pytest.raises(StateRejected, match="jumps"):
        c.compute(10 * MS + 1000 * 10 ** 9, q_hold(model), np.zeros(model.n))
    c.compute(11 * MS, q_hold(model), np.zeros(model.n))  # the old clock goes on
    c.set_trajectory(hold(q_hold(model), 10.0), 0)
    c.compute(10 * MS + 1000 * 10 ** 9, q_hold(model), np.zeros(model.n))  # a new one
    assert c.guard.last_ns == 10 * MS + 1000 * 10 ** 9


class FailsOnce:
    """A law that raises LinAlgError at one step (as a singular M^ solve would), else
    delegates: the fault injected, the rest of the controller real."""

    def __init__(self, law, at: float):
        self.law, self.at, self.name = law, at, law.name

    def compute(self, t, q, v, q_d, v_d, a_d):
        if t == self.at:
            raise np.linalg.LinAlgError("Singular matrix")
        return self.law.compute(t, q, v, q_d, v_d, a_d)

    def observe_applied(self, tau):
        self.law.observe_applied(tau)

    def state(self):
        return self.law.state()


def test_a_failing_law_step_commands_gravity_and_the_law_comes_back(model):
    c, twin = controller(model, "computed_torque"), controller(model, "computed_torque")
    c.switch.law = FailsOnce(c.switch.law, 0.005)
    for stamp, q, v in valid_states(model, 1, 10):
        tau, expected = c.compute(stamp, q, v), twin.compute(stamp, q, v)
        if stamp == 5 * MS:
            assert_allclose(tau, np.clip(model.gravity(q), -model.limits.effort,
                                         model.limits.effort), rtol=0, atol=0)
            assert "g(q) commanded" in c.last_event
        else:
            assert_allclose(tau, expected, rtol=0, atol=0)
    assert c.events["law failures"] == 1


@given(st.data())
def test_a_state_is_accepted_exactly_when_every_joint_is_within_its_box(data):
    model = RobotModel.from_urdf("iiwa")
    margin = default_margin(model)
    guard = StateGuard(model, margin, 2.0, 1.0)
    lo, hi = model.limits.lower - margin, model.limits.upper + margin
    width = hi - lo
    x = np.array(data.draw(st.lists(st.floats(-0.5, 1.5), min_size=model.n, max_size=model.n)))
    y = np.array(data.draw(st.lists(st.floats(-1.5, 1.5), min_size=model.n, max_size=model.n)))
    q, v = lo + x * width, y * 2.0 * model.limits.velocity
    inside = bool(np.all((lo <= q) & (q <= hi))
                  and np.all(np.abs(v) <= 2.0 * model.limits.velocity))
    try:
        guard.check(MS, q, v)
        accepted = True
    except StateRejected:
        accepted = False
    assert accepted == inside and (guard.last_ns == MS) == inside


# --- a new time base: a gap, a restarted plant, a replayed bag ------------------------------
def guard(model):
    return StateGuard(model, default_margin(model), 2.0, 1.0)


@pytest.mark.parametrize("case, first_ns, step_ns", [
    ("gap +5 s", 14_010 * MS, MS), ("plant restarted at 0", 0, MS),
    ("replayed bag 2 s back", 7_007 * MS, MS),
    ("lockstep re-sends at 0", 0, 0)])
def test_consistent_states_on_a_new_clock_are_taken_as_its_start(model, case, first_ns,
                                                                  step_ns):
    g, q, v = guard(model), q_hold(model), np.zeros(model.n)
    for k in range(1, 11):
        assert g.check(k * MS + 9_000 * MS, q, v) is False  # the old clock, at 9.001-9.010 s
    n = g.recovery_states
    for i in range(n - 1):
        with pytest.raises(StateRejected, match=f"; {i + 1} of {n} states on a new clock"):
            g.check(first_ns + i * step_ns, q, v)
    assert g.last_ns == 9_010 * MS  # nothing changed while it was a candidate
    assert g.check(first_ns + (n - 1) * step_ns, q, v) is True
    assert g.last_ns == first_ns + (n - 1) * step_ns
    assert g.check(first_ns + n * step_ns + MS, q, v) is False  # the new clock goes on
    with pytest.raises(StateRejected, match="1 of 5 states on a new clock"):
        g.check(9_011 * MS, q, v)  # now the old clock is the foreign one


def test_a_hostile_stamp_between_states_of_a_live_clock_never_takes_over(model):
    """Candidates must be consecutive: every state accepted on the old clock, an implausible
    state or a negative stamp starts the count again; a repeat of the last accepted stamp
    never counts (it would be answered twice)."""
    g, q, v = guard(model), q_hold(model), np.zeros(model.n)
    g.check(MS, q, v)
    for k in range(2, 40):
        g.check(k * MS, q, v)                         # the live plant
        with pytest.raises(StateRejected, match="1 of 5"):
            g.check(1000 * k * MS + 10 ** 12, q, v)   # a replay on another clock between
    for old_ns, (bad_q, stamp) in ((40 * MS, (q + 1e3, 10 ** 12 + 4 * MS)),
                                   (41 * MS, (q, -MS))):
        for i in range(4):
            with pytest.raises(StateRejected, match=f"{i + 1} of 5"):
                g.check(10 ** 12 + i * MS, q, v)
        with pytest.raises(StateRejected, match="outside|negative"):
            g.check(stamp, bad_q, v)                  # breaks the chain
        with pytest.raises(StateRejected, match="1 of 5"):
            g.check(10 ** 12 + 5 * MS, q, v)
        g.check(old_ns, q, v)                         # the old clock again: reset
    for _ in range(10):
        with pytest.raises(StateRejected, match=r"does not advance \(last"):
            g.check(g.last_ns, q, v)                  # a re-sent answered state: no count
    assert g.chain is None


def test_candidates_that_jump_among_themselves_are_no_clock(model):
    g, q, v = guard(model), q_hold(model), np.zeros(model.n)
    g.check(MS, q, v)
    for i, stamp in enumerate((10 ** 10, 2 * 10 ** 10, 10 ** 10 + MS, 3 * 10 ** 10)):
        with pytest.raises(StateRejected, match="1 of 5"):  # +10 s, back 10 s, +20 s
            g.check(stamp, q, v)


def test_after_a_gap_the_controller_goes_on_as_if_there_was_none(model):
    """A plant restarted at sim time 0 after 10 ms, then a +5 s gap: after RECOVERY_STATES
    candidates the controller answers again without a restart; the laws' and the
    trajectory's time go on by one control period from the last accepted state, so the
    torque and the adaptive estimate equal those of a twin that saw the same states on one
    clock (the estimate never takes a step across the gap), and a blend goes on."""
    from torque_control.trajectories import standard_sinusoid
    c, twin = (controller(model, "passivity_adaptive", blend_time=0.01) for _ in range(2))
    for x in (c, twin):
        x.set_trajectory(standard_sinusoid(model), 0)
    states = list(valid_states(model, 1, 30, seed=3))
    for (stamp, q, v) in states[:10]:
        assert_allclose(c.compute(stamp, q, v), twin.compute(stamp, q, v), rtol=0, atol=0)
    for x in (c, twin):
        x.apply({"controller_type": "adaptive_inverse_dynamics"})  # a blend going on
    n, k = c.guard.recovery_states, 10
    for clock_start in (0, 5_000 * MS + 20 * MS):   # restarted plant, then a gap of 5 s
        for i in range(n - 1):
            with pytest.raises(StateRejected, match="states on a new clock"):
                c.compute(clock_start + i * MS, *states[k + i][1:])
        _, q, v = states[k + n - 1]
        assert_allclose(c.compute(clock_start + (n - 1) * MS, q, v),
                        twin.compute((k + 1) * MS, q, v), rtol=0, atol=1e-9)
        assert_allclose(c.reference[0], twin.reference[0], rtol=0, atol=1e-12)
        k += 1
        for i in range(n, n + 4):  # and on, at 1 ms steps of the new clock
            _, q, v = states[k + n - 1]
            assert_allclose(c.compute(clock_start + i * MS, q, v),
                            twin.compute((k + 1) * MS, q, v), rtol=0, atol=1e-9)
            k += 1
        assert_allclose(c.pi_hat, twin.pi_hat, rtol=0, atol=1e-12)
    assert c.events["clock restarts"] == 2 and "new state clock accepted" in (
        c.event_reasons["clock restarts"])
    assert c.events["rejected states"] == 2 * (n - 1)
    assert c.blending == twin.blending
