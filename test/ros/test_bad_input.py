"""The controller under bad input, with the probe as the plant: joint states in another order
are reordered; missing joints, wrong lengths, NaN/Inf are dropped, counted and reported, and
no torque is sent for them; a lost state stream stops the commands (state watchdog); a bad
trajectory is rejected with a log line and the previous one stays active."""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from ros_testing import HeldStandInPlant, stamp_ns, status_fields
from sensor_msgs.msg import JointState
from torque_control.laws import make_law
from torque_control.model import RobotModel
from torque_control.trajectories import hold
from torque_control_ros.conversions import joint_state, trajectory_msg

STATE_TIMEOUT = 0.5  # [s]
MODEL = RobotModel.from_urdf("iiwa")
NAMES = list(MODEL.joint_names)
Q_HOLD = 0.3 * (MODEL.limits.upper + MODEL.limits.lower) + 0.1
RNG = np.random.default_rng(4)


class Plant(HeldStandInPlant):
    """The stand-in plant; `answer` waits for the command and reference of a state."""

    def send(self, msg: JointState) -> int:
        return self.publish(msg)

    def answer(self, stamp: int, timeout: float = 10.0):
        """(command, reference) of the state sent with `stamp`."""
        def found():
            for k, ref in enumerate(self.references):
                if stamp_ns(ref) == stamp:
                    return k + 1
            return None
        k = self.probe.wait_for(found, timeout, f"the answer to the state at {stamp} ns") - 1
        self.probe.wait_for(lambda: len(self.commands) > k, timeout, "its command")
        return np.array(self.commands[k].data), self.references[k]


def state(q, v, order=None) -> JointState:
    order = range(len(NAMES)) if order is None else order
    return joint_state([NAMES[i] for i in order], 0, q[list(order)], v[list(order)],
                       np.zeros(len(NAMES)))


def expected_torque(q, v) -> np.ndarray:
    return make_law("pd_gravity", MODEL).compute(0.0, q, v, Q_HOLD, np.zeros(7), np.zeros(7))


def random_state():
    return Q_HOLD + RNG.uniform(-0.2, 0.2, 7), RNG.uniform(-0.5, 0.5, 7)


@pytest.fixture(scope="module")
def plant(node_processes, probe):
    fake = Plant(probe)
    controller = fake.start(node_processes, {"controller_type": "pd_gravity",
                                             "state_timeout": STATE_TIMEOUT},
                            trajectory_msg(hold(Q_HOLD, 5.0), NAMES),
                            lambda: fake.send(state(*random_state())))
    yield fake
    assert node_processes.stop(controller) == 0, node_processes.log(controller)


def test_states_in_another_order_are_reordered_by_name(plant):
    q, v = random_state()
    tau, _ = plant.answer(plant.send(state(q, v)))
    shuffled, _ = plant.answer(plant.send(state(q, v, order=RNG.permutation(7))))
    assert np.max(np.abs(tau - expected_torque(q, v))) < 1e-12
    assert np.array_equal(shuffled, tau)


BAD = {
    "missing joint": lambda q, v: joint_state(NAMES[:6], 0, q[:6], v[:6], np.zeros(6)),
    "short positions": lambda q, v: JointState(name=NAMES, position=q[:5].tolist(),
                                               velocity=v.tolist()),
    "no velocities": lambda q, v: JointState(name=NAMES, position=q.tolist()),
    "NaN position": lambda q, v: state(np.where(np.arange(7) == 3, np.nan, q), v),
    "Inf velocity": lambda q, v: state(q, np.where(np.arange(7) == 6, np.inf, v)),
    "repeated name": lambda q, v: JointState(name=NAMES[:6] + [NAMES[0]],
                                             position=q.tolist(), velocity=v.tolist()),
}


def statuses(plant):
    """(status, fields) of every /diagnostics of the controller so far."""
    for msg in list(plant.diagnostics):
        yield msg.status[0], status_fields(msg.status[0])


def first_with(plant, drops: int):
    """The first status that counts at least `drops` dropped states in total, or None."""
    return next(((status, fields) for status, fields in statuses(plant)
                 if int(fields["dropped messages (total)"]) >= drops), None)


def test_bad_states_are_dropped_counted_and_reported_and_never_give_a_nan(plant):
    plant.probe.wait_for(lambda: plant.diagnostics, 5.0, "a status")
    before = max(int(fields["dropped messages (total)"]) for _, fields in statuses(plant))
    bad_stamps = []
    for k, name in enumerate(BAD, start=1):
        # The controller keeps the newest state only: the next one is sent once this one is
        # counted (its 1 Hz status), so none can replace another in its one-sample queue.
        bad_stamps.append(plant.send(BAD[name](*random_state())))
        status, fields = plant.probe.wait_for(lambda k=k: first_with(plant, before + k), 5.0,
                                              f"drop {k} ({name}) in the status")
        assert status.level >= DiagnosticStatus.WARN and "dropped" in status.message
        assert int(fields["dropped messages (total)"]) == before + k
        assert "JointState" in fields["last drop reason"]
    q, v = random_state()
    tau, _ = plant.answer(plant.send(state(q, v)))  # a good one after them is answered
    assert np.max(np.abs(tau - expected_torque(q, v))) < 1e-12
    assert not any(plant.answered(s) for s in bad_stamps)
    assert all(np.all(np.isfinite(c.data)) for c in plant.commands)


def test_without_fresh_states_the_controller_stops_and_says_so(plant, node_processes):
    plant.answer(plant.send(state(*random_state())))
    commands = len(plant.commands)

    def lost():
        return any(msg.status[0].level == DiagnosticStatus.ERROR
                   and "no JointState" in msg.status[0].message for msg in plant.diagnostics)

    plant.probe.wait_for(lost, STATE_TIMEOUT + 5.0, "the state loss in the status")
    assert len(plant.commands) == commands
    assert f"no JointState for {STATE_TIMEOUT} s: stopped commanding" in \
        node_processes.log(plant.controller)
    plant.answer(plant.send(state(*random_state())))  # and it resumes with the states
    assert "joint states are back" in node_processes.log(plant.controller)


def points(times, positions):
    traj = hold(Q_HOLD, 1.0)
    msg = trajectory_msg(traj, NAMES)
    msg.points = msg.points[:1] * len(times)
    for p, t, q in zip(msg.points, times, positions):
        p.time_from_start.sec, p.time_from_start.nanosec = int(t), int(round((t % 1) * 1e9))
        p.positions = list(q)
    return msg


def bad_trajectories():
    upper = MODEL.limits.upper
    unknown = trajectory_msg(hold(Q_HOLD - 0.1, 1.0), NAMES)
    unknown.joint_names[2] = "elbow_of_another_robot"
    ragged = trajectory_msg(hold(Q_HOLD - 0.1, 1.0), NAMES)
    ragged.points[1].velocities = [0.0] * 3
    return {
        "unknown joint name": unknown,
        "non-increasing times": points([0.0, 1.0, 1.0], [Q_HOLD - 0.1] * 3),
        "non-finite position": points([0.0, 1.0], [Q_HOLD, np.where(np.arange(7) == 1,
                                                                     np.nan, Q_HOLD)]),
        "outside the position limits": points([0.0, 1.0], [Q_HOLD, upper + 0.05]),
        "ragged point": ragged,
    }


@pytest.mark.parametrize("case", list(bad_trajectories()))
def test_a_bad_trajectory_is_rejected_and_the_previous_one_stays(plant, node_processes, case):
    rejections = node_processes.log(plant.controller).count("trajectory rejected")
    plant.trajectories.publish(bad_trajectories()[case])
    plant.probe.wait_for(
        lambda: node_processes.log(plant.controller).count("trajectory rejected") > rejections,
        5.0, "the rejection in the log")
    _, reference = plant.answer(plant.send(state(*random_state())))
    assert np.array_equal(np.array(reference.position), Q_HOLD)
