"""The controller node as a hostile publisher and a clumsy user would try it, with the probe as
the plant: absurd, out-of-limit and non-finite states and stamps that stall, go back or jump
are dropped, named on /diagnostics (ERROR while they come, OK after), and change nothing: the
valid states after them are answered exactly as a core controller that never saw them
answers; gains the 1 kHz loop cannot hold and bools are refused with the reason; no command
on the wire exceeds torque_limits or the torque-rate limit."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_testing import EVERY_MESSAGE, HeldStandInPlant, stamp_ns, status_fields
from std_msgs.msg import Float64MultiArray
from torque_control.controller import Controller
from torque_control.model import RobotModel
from torque_control.state_guard import StateRejected
from torque_control.trajectories import hold
from torque_control_ros.conversions import joint_state, read_trajectory, trajectory_msg
from torque_control_sim.scenarios import build_scenario

LAW = "passivity_adaptive"
SCENARIO = build_scenario("nominal", RobotModel.from_urdf("iiwa"))
MODEL = SCENARIO.nominal
NAMES = list(MODEL.joint_names)
Q_HOLD = 0.3 * (MODEL.limits.upper + MODEL.limits.lower) + 0.1
RNG = np.random.default_rng(10)
NS = 1_000_000_000


class Plant(HeldStandInPlant):
    """The stand-in plant; every state sent is kept (stamp, q, v) for the twin."""

    def __init__(self, probe):
        super().__init__(probe)
        self.estimates = probe.collect(Float64MultiArray, "/controller/parameter_estimates",
                                       EVERY_MESSAGE)
        self.sent = []      # (stamp, q, v) in order

    def send(self, q, v, stamp=None) -> int:
        """A state at the next 1 ms of the clock, or at `stamp` (the clock stays)."""
        stamp = self.publish(joint_state(NAMES, 0, q, v, np.zeros(len(NAMES))), stamp)
        self.sent.append((stamp, np.array(q, dtype=float), np.array(v, dtype=float)))
        return stamp

    def step(self, q=None, v=None, timeout: float = 10.0) -> int:
        """A valid state, waited for until answered (lockstep)."""
        q, v = (Q_HOLD + RNG.uniform(-0.2, 0.2, 7), RNG.uniform(-0.5, 0.5, 7)) if q is None \
            else (q, v)
        stamp = self.send(q, v)
        self.probe.wait_for(lambda: self.answered(stamp), timeout, f"the answer to {stamp}")
        return stamp

    def statuses(self):
        return [m.status[0] for m in self.diagnostics]


def implausible(status) -> int:
    """The implausible states a status counts in total."""
    return int(status_fields(status)["implausible states (total)"])


def set_parameters(probe, values: dict):
    request = SetParameters.Request(
        parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    return probe.call(SetParameters, "/controller/set_parameters", request).results


@pytest.fixture(scope="module")
def plant(node_processes, probe):
    fake = Plant(probe)
    msg = trajectory_msg(hold(Q_HOLD, 60.0), NAMES)
    fake.trajectory = read_trajectory(msg, MODEL.joint_names, MODEL.limits)[0]
    controller = fake.start(node_processes, {"controller_type": LAW, "state_timeout": 30.0},
                            msg, lambda: fake.send(Q_HOLD, np.zeros(7)))
    probe.wait_for(lambda: fake.answered(fake.stamp), 10.0, "the last start-up state")
    yield fake
    assert node_processes.stop(controller) == 0, node_processes.log(controller)


def hostile_states():
    """name -> (q, v, stamp: None = the clock's next, or a function of the last stamp)."""
    q, v, one = Q_HOLD, np.zeros(7), np.eye(7)[2]
    lim = MODEL.limits
    return {
        "q = 1e308": (q + 1e308 * one, v, None),
        "v = 1e308": (q, v + 1e308 * one, None),
        "q NaN": (np.where(one > 0, np.nan, q), v, None),
        "q 1e3 rad": (q + 1e3 * one, v, None),
        "q 1e150 rad": (q + 1e150 * one, v, None),
        "q 0.1 rad past limit + margin": (np.where(one > 0, lim.upper + 0.1 * (
            lim.upper - lim.lower) + 0.1, q), v, None),
        "v 10 x the limit": (q, 10.0 * lim.velocity * one, None),
        "stamp zero": (q, v, lambda last: 0),
        "stamp backwards": (q, v, lambda last: last - 5_000_000),
        "stamp negative": (q, v, lambda last: -NS),
        "stamp +1000 s": (q, v, lambda last: last + 1000 * NS),
    }


def test_hostile_states_are_dropped_reported_and_change_nothing(plant):
    for _ in range(20):
        plant.step()
    plant.probe.wait_for(lambda: plant.diagnostics, 5.0, "a status")
    before = implausible(plant.statuses()[-1])
    t_bad = time.monotonic()
    hostile, fresh = [], []  # fresh: on the clock's next stamp, never answered before
    for k, (name, (q, v, stamp)) in enumerate(hostile_states().items(), start=1):
        hostile.append(plant.send(q, v, None if stamp is None else stamp(plant.stamp)))
        if stamp is None:
            fresh.append(hostile[-1])
        # The controller keeps the newest state only: the next one goes once this one is
        # counted (its 1 Hz status), so none is replaced unseen in its one-sample queue.
        plant.probe.wait_for(lambda k=k: any(implausible(s) >= before + k
                                             for s in plant.statuses()), 5.0,
                             f"hostile state {k} ({name}) in the status")
        if k == 1:
            t_error = time.monotonic() - t_bad
        plant.step()  # each one between valid states
    errors = lambda: [s for s in plant.statuses() if s.level == DiagnosticStatus.ERROR  # noqa
                      and "implausible states" in s.message]
    assert errors()
    t_last, n_before_ok = time.monotonic(), len(plant.diagnostics)
    after = [plant.step() for _ in range(50)]  # valid states again: every one answered
    deadline = time.monotonic() + 10.0
    while not any(s.level == DiagnosticStatus.OK for s in plant.statuses()[n_before_ok:]):
        assert time.monotonic() < deadline, "no OK status after the hostile states"
        after.append(plant.step())
    t_ok = time.monotonic() - t_last

    assert implausible(errors()[-1]) == before + len(hostile)
    assert not any(plant.answered(s) for s in fresh)
    plant.probe.wait_for(lambda: len(plant.commands) == len(plant.references), 5.0,
                         "every command")
    # The twin: a core controller fed everything the node was sent, in order.
    twin = Controller(MODEL, {"controller_type": LAW,
                              "torque_limits": SCENARIO.torque_limits.tolist()})
    twin.set_trajectory(plant.trajectory, None)
    by_stamp = {stamp_ns(r): np.array(c.data) for r, c in zip(plant.references, plant.commands)}
    first = min(by_stamp)
    rejected, deviation = 0, 0.0
    for stamp, q, v in plant.sent[[s for s, _, _ in plant.sent].index(first):]:
        try:
            tau = twin.compute(stamp, q, v)
        except StateRejected:
            rejected += 1
            continue
        deviation = max(deviation, float(np.max(np.abs(tau - by_stamp[stamp]))))
    assert rejected == len(hostile) and deviation == 0.0
    assert all(np.all(np.isfinite(c.data)) for c in plant.commands)
    assert np.all(np.isfinite(plant.estimates[-1].data))
    print(f"\nhostile states: {len(hostile)} dropped, {len(after)}/{len(after)} valid states "
          f"after them answered, max |tau - twin| {deviation:g} N m, ERROR "
          f"{t_error:.2f} s after the first, OK {t_ok:.2f} s after the last")


@pytest.mark.parametrize("changes, reason", [
    ({"computed_torque.kp": 1e300}, "computed_torque.kp/kv: joint 1 would make the loop"),
    ({"computed_torque.kp": 1e6}, "computed_torque.kp/kv: joint 1 would make the loop"),
    ({f"{LAW}.kp": 1e6}, f"{LAW}.kp/kv: joint 1 would make the loop"),
    ({f"{LAW}.kv": True}, f"{LAW}.kv: must be a number"),
    ({f"{LAW}.kp": [True] * 7}, f"{LAW}.kp: must be a number"),
    ({"torque_limits": [True] * 7}, "torque_limits: must be a number"),
])
def test_unstable_and_bool_gains_are_refused_with_the_reason(plant, changes, reason):
    (result,) = set_parameters(plant.probe, changes)
    assert not result.successful and reason in result.reason, result.reason
    tau = by_answer(plant, plant.step())
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= SCENARIO.torque_limits)


def by_answer(plant, stamp):
    k = next(i for i, r in enumerate(plant.references) if stamp_ns(r) == stamp)
    plant.probe.wait_for(lambda: len(plant.commands) > k, 5.0, "the command")
    return np.array(plant.commands[k].data)


def test_no_command_on_the_wire_exceeds_the_torque_or_rate_limit(plant):
    limit, rate = 5.0, 2000.0  # [N m], [N m/s]
    results = set_parameters(plant.probe, {"torque_limits": [limit],
                                           "torque_rate_limit": [rate]})
    assert all(r.successful for r in results), results
    k0 = len(plant.commands)
    far = np.where(np.arange(7) % 2 == 0, MODEL.limits.upper, MODEL.limits.lower) * 0.9
    for k in range(60):  # far from the hold: the law asks for far more than 5 N m
        plant.step(far if k % 20 < 10 else Q_HOLD, np.zeros(7))
    taus = np.array([c.data for c in plant.commands[k0:]])
    stamps = np.array([stamp_ns(r) for r in plant.references[k0:]]) * 1e-9
    assert np.max(np.abs(taus)) <= limit and np.max(np.abs(taus)) == limit
    steps = np.abs(np.diff(taus, axis=0)) / np.diff(stamps)[:, None]
    assert np.max(steps) <= rate * (1 + 1e-9)
    results = set_parameters(plant.probe, {"torque_limits": SCENARIO.torque_limits.tolist(),
                                           "torque_rate_limit": [0.0]})
    assert all(r.successful for r in results), results  # restored: the full torque again
    plant.step(far, np.zeros(7))
    tau = by_answer(plant, plant.step(far, np.zeros(7)))
    assert np.max(np.abs(tau)) > limit
    print(f"\nwire: max |tau| {np.max(np.abs(taus)):g} N m (limit {limit:g}), max |dtau/dt| "
          f"{np.max(steps):.6g} N m/s (limit {rate:g}) over {len(taus)} commands")


def dropped(plant) -> int:
    """The dropped states the controller's newest status counts in total (0 before any)."""
    return max((int(status_fields(s)["dropped messages (total)"]) for s in plant.statuses()),
               default=0)


def seen(plant, stamp=None, timeout: float = 5.0) -> tuple[int, bool]:
    """A hold state sent (at `stamp`, or the clock's next) and waited for until the
    controller answered or counted it as dropped: it keeps the newest state only, so the
    next one may go without replacing this one unseen. (its stamp, answered)."""
    before = dropped(plant)
    stamp = plant.send(Q_HOLD, np.zeros(7), stamp)
    plant.probe.wait_for(lambda: plant.answered(stamp) or dropped(plant) > before, timeout,
                         f"the state at {stamp} answered or dropped")
    return stamp, plant.answered(stamp)


def resend_until_answered(plant, stamp: int, timeout: float = 10.0):
    """The lockstep plant's way: the state re-sent until answered; the count."""
    sends, deadline = 1, time.monotonic() + timeout
    while not seen(plant, stamp)[1]:
        assert time.monotonic() < deadline, f"state {stamp} never answered ({sends} sends)"
        sends += 1
    return sends


def test_a_new_state_clock_is_answered_again_without_a_restart(plant):
    """A plant stand-in whose stamps jump by more than max_stamp_jump (1 s), then restarts at
    sim time 0, then jumps as a realtime plant streaming 1 ms states would: each time the
    controller answers again after RECOVERY_STATES consistent states, no lifecycle
    restart, WARN "new state clock(s) accepted" on /diagnostics."""
    from torque_control.state_guard import RECOVERY_STATES
    for _ in range(5):
        plant.step()
    n_diag, restarts, figures = len(plant.diagnostics), [], []
    for case, new_stamp in (("lockstep, +5 s gap", plant.stamp + 5 * NS),
                            ("lockstep, restarted at 0", 0)):
        t0 = time.monotonic()
        plant.stamp = new_stamp
        sends = resend_until_answered(plant, plant.stamp)
        figures.append(f"{case}: answered after {sends} sends, {time.monotonic() - t0:.2f} s")
        assert sends == RECOVERY_STATES, figures[-1]
        for _ in range(10):
            plant.step()  # the new clock goes on, every state answered
    t0 = time.monotonic()
    plant.stamp += 30 * NS  # streaming: a new stamp every 1 ms, not waiting for answers
    streamed = [seen(plant) for _ in range(3 * RECOVERY_STATES)]
    answered = [a for _, a in streamed]
    figures.append(f"streaming, +30 s: first answered state {answered.index(True) + 1} of "
                   f"{len(streamed)}, {time.monotonic() - t0:.2f} s")
    assert answered == [False] * (RECOVERY_STATES - 1) + [True] * (
        len(streamed) - RECOVERY_STATES + 1), answered
    plant.step()
    warns = lambda: [s for s in plant.statuses()[n_diag:] if "new state clock" in s.message]  # noqa
    plant.probe.wait_for(lambda: warns() and int(status_fields(plant.statuses()[-1])[
        "clock restarts (total)"]) == 3, 5.0, "the clock restarts on /diagnostics")
    restarts = warns()  # ERROR too, in the periods with the candidates (dropped)
    assert all("accepted (new state clock accepted after" in s.message and s.level >= (
        DiagnosticStatus.WARN) for s in restarts), restarts
    n_ok, deadline = len(plant.diagnostics), time.monotonic() + 10.0
    while not any(s.level == DiagnosticStatus.OK for s in plant.statuses()[n_ok:]):
        assert time.monotonic() < deadline, "no OK status after the new clock"
        plant.step()  # OK again the first period without a fault
    assert all(np.all(np.isfinite(c.data)) and np.all(np.abs(c.data) <= SCENARIO.torque_limits)
               for c in plant.commands)
    assert np.all(np.isfinite(plant.estimates[-1].data))
    print(f"\nnew state clock: {'; '.join(figures)}; /diagnostics: {restarts[0].message!r}")
