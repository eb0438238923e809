"""The replay's read path: channels routed (a topic nobody uses skipped unread, yet counted),
JointStates read as arrays exactly as mcap_ros2 decodes them (the learned layout checked on
every message), and the report's replay beside it giving what the replay gives."""

import glob
import os

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from numpy.testing import assert_array_equal
from torque_control_runs import offline_replay, report, steps_beside
from torque_control_runs.cdr_decode import (Float64ArrayData, JointStateArrays,
                                            float64_array_data)
from torque_control_runs.cdr_encode import float64_multi_array, joint_state
from torque_control_runs.contract import STATE_TOPIC
from torque_control_runs.mcap_reader import McapRun

FIXTURES = sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "fixtures",
                                         "*.mcap")))
JOINT_STATE = "sensor_msgs/msg/JointState"


def _decoded(path: str, schema_name: str):
    """(topic, raw CDR, mcap_ros2's message) of every message of that type in the file."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages():
            if schema.name == schema_name:
                yield channel.topic, message.data, msg


@pytest.mark.parametrize("path", FIXTURES[:3], ids=os.path.basename)
def test_joint_state_arrays_match_mcap_ros2_on_every_state(path):
    readers, checked = {}, 0
    for topic, data, msg in _decoded(path, JOINT_STATE):
        read = readers.setdefault(topic, JointStateArrays())  # one per stream
        stamp, names, position, velocity, effort = read(data)
        assert stamp == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert names == tuple(msg.name)
        for got, expected in ((position, msg.position), (velocity, msg.velocity),
                              (effort, msg.effort)):
            assert got.dtype == np.float64 and got.flags.writeable
            assert_array_equal(got, np.asarray(expected, float))
        checked += 1
    assert checked > 2000  # states and references of 1500 steps


def _state(names, position, velocity, effort, stamp=(3, 250)):
    return joint_state({"header": {"stamp": {"sec": stamp[0], "nanosec": stamp[1]},
                                   "frame_id": ""}, "name": names, "position": position,
                        "velocity": velocity, "effort": effort})


def _outcome(read, data):
    try:
        stamp, names, *arrays = read(data)
    except ValueError:
        return "refused"
    return stamp, names, [a.tolist() for a in arrays]


def test_a_learned_layout_is_checked_on_every_message():
    """Messages of the learned length that differ where the layout lives are read as a
    fresh reader reads them (which knows no layout), never through the learned one."""
    names = [f"j{k}" for k in range(7)]
    rng = np.random.default_rng(7)
    x = rng.normal(size=(3, 8))
    learned = _state(names, x[0, :7], x[1, :7], x[2, :7])
    others = [
        _state(names, x[0, :7], x[1, :7], x[2, :7], stamp=(-2, 999_999_999)),  # stamp only
        _state(names, x[0, :8], x[1, :6], x[2, :7]),       # same length, other counts
        _state(names, x[0, :7], x[1, :7], x[2, :6]),       # shorter
        _state(names[:6] + ["k6"], x[0, :7], x[1, :7], x[2, :7]),  # other names, same size
        _state(names, x[0, :7], x[1, :7], []),             # no effort
        learned + b"\0" * 8,                               # bytes left over
        learned[:-8],                                      # cut short
        b"\x01\x00" + learned[2:],                         # big-endian header
        learned,
    ]
    read = JointStateArrays()
    assert _outcome(read, learned)[0] == 3 * 10**9 + 250
    for k, data in enumerate(others):
        assert _outcome(read, data) == _outcome(JointStateArrays(), data), k
        read(learned)  # the learned layout again before the next one
    assert _outcome(read, others[1])[2][0] == x[0, :8].tolist()


@pytest.mark.parametrize("path", FIXTURES[:3], ids=os.path.basename)
def test_float64_array_data_match_mcap_ros2_on_every_array(path):
    readers, checked = {}, 0
    for topic, data, msg in _decoded(path, "std_msgs/msg/Float64MultiArray"):
        values = readers.setdefault(topic, Float64ArrayData())(data)
        assert values.dtype == np.float64 and values.flags.writeable
        assert_array_equal(values, np.asarray(msg.data, float))
        checked += 1
    assert checked >= 3000  # commands, errors (and estimates) of 1500 steps


def _array(labels, data, offset=0):
    return float64_multi_array({"layout": {"dim": [{"label": label, "size": 1, "stride": 1}
                                                   for label in labels],
                                           "data_offset": offset}, "data": data})


def _array_outcome(read, data):
    try:
        return read(data).tolist()
    except ValueError:
        return "refused"


def test_a_learned_array_layout_is_checked_on_every_message():
    x = np.random.default_rng(3).normal(size=12).tolist()
    learned = _array(["q1,q2", "state_ns:1000"], x[:7])
    others = [
        _array(["q1,q2", "state_ns:1001"], x[1:8], offset=3),  # values, label text
        _array(["q1,q2,q3", "state_ns:1"], x[:7]),            # label lengths
        _array(["q1,q2", "state_ns:1000", ""], x[:6]),         # one dim more, one value less
        _array(["q1,q2", "state_ns:1000000000"], x[:6]),       # label longer, data shorter
        _array(["q1,q2"], x[:9]),                              # one dim less
        _array(["q1,q2", "state_ns:1000"], []),
        learned + b"\0" * 8, learned[:-8], b"\x01\x00" + learned[2:],
    ]
    read = Float64ArrayData()
    assert _array_outcome(read, learned) == x[:7]
    for k, data in enumerate(others):
        assert _array_outcome(read, data) == _array_outcome(
            lambda d: float64_array_data(d)[0], data), k
        read(learned)


def test_routed_reader_skips_channels_and_counts_them():
    path = FIXTURES[0]
    run, seen, asked = McapRun(path, stream=True), [], []

    def route(topic, msg_type, installed, decoder):
        asked.append(topic)
        if topic != STATE_TOPIC:
            return None  # skipped unread
        return lambda sequence, log_time, publish_time, data: seen.append(data) or ()

    assert list(run.iter_routed(route)) == []
    everything = McapRun(path)
    assert sorted(asked) == sorted(set(m.topic for m in everything.messages))
    assert seen == [m.data for m in everything.topic(STATE_TOPIC)]
    assert run.counts_read() == everything.counts()


def _same_result(a, b) -> None:
    assert_array_equal(a.deviation, b.deviation)
    assert_array_equal(a.t, b.t)
    assert_array_equal(a.tau, b.tau)
    assert [(s.start_t, s.end_t, s.steps, s.exact) for s in a.segments] == \
        [(s.start_t, s.end_t, s.steps, s.exact) for s in b.segments]
    assert sorted(a.signals) == sorted(b.signals)
    for name in a.signals:
        assert_array_equal(a.signals[name], b.signals[name])


@pytest.mark.parametrize("cores", [{0}, {0, 1}], ids=["one core", "two cores"])
def test_the_reports_replay_is_the_replay(cores, monkeypatch):
    path = os.path.join(os.path.dirname(__file__), "..", "fixtures",
                        "passivity_adaptive.mcap")
    monkeypatch.setattr(steps_beside, "available", lambda: len(cores) > 1)
    data, result = report.read(path, replay=True)
    _same_result(result, offline_replay.replay(offline_replay.load(path)))
    assert data.figures["steps"] == result.compared


def test_an_error_of_the_replay_beside_is_the_reports(monkeypatch):
    """The child's error reaches the report (the CLI makes it one line)."""
    def broken(path):
        raise ValueError("the replay broke")
    monkeypatch.setattr(report, "_replayed", broken)  # the forked child has it too
    monkeypatch.setattr(steps_beside, "available", lambda: True)
    with pytest.raises(ValueError, match="the replay broke"):
        report.read(FIXTURES[0], replay=True)


def _fields(step) -> tuple:
    arrays = [step.q, step.v, step.tau, *(step.reference or ()), step.estimate]
    return (step.stamp_ns, step.sequence, [None if a is None else a.tolist() for a in arrays],
            [(kind, repr(payload)) for kind, payload, _ in step.events])


def _lossy(tmp_path) -> str:
    """passivity_adaptive with a gap (states and errors lost), a lost command and lost
    estimates: steps the reader hands over as objects, not in its blocks."""
    from test_fixtures import _copy_with_parameters, fixture

    drops = {"/joint_states": (300, 309), "/controller/tracking_error": (300, 309),
             "/controller/commands": (700, 702),
             "/controller/parameter_estimates": (900, 1000)}

    def keep(k, m):
        first, last = drops.get(m.topic, (1, 0))
        return not first <= m.sequence <= last
    path = str(tmp_path / "lossy.mcap")
    _copy_with_parameters(fixture("passivity_adaptive"), path, {}, keep)
    return path


@pytest.mark.parametrize("lossy", [False, True], ids=["whole", "lossy"])
def test_the_steps_read_beside_are_the_steps(lossy, tmp_path, monkeypatch):

    monkeypatch.setattr(steps_beside, "available", lambda: True)
    path = _lossy(tmp_path) if lossy else FIXTURES[0]
    here, beside = offline_replay.load(path), offline_replay.load(path)
    expected = [_fields(s) for s in here.iter_steps()]
    got = list(beside.iter_steps(beside=True))
    assert all(s.state_data is None for s in got)  # not carried
    assert [_fields(s) for s in got] == expected
    assert (beside.stats, beside.types, beside.counts, beside.truncated) == \
        (here.stats, here.types, here.counts, here.truncated)
    if lossy:
        assert here.stats.holes == 10 and here.stats.losses
        assert sum(s.estimate is None for s in got) > 50


def test_a_replay_that_stops_early_ends_its_reader(monkeypatch):

    monkeypatch.setattr(steps_beside, "available", lambda: True)
    children = []
    start = steps_beside.get_context("fork").Process.start

    def started(process):
        children.append(process)
        start(process)
    monkeypatch.setattr(steps_beside.get_context("fork").Process, "start", started)
    steps = offline_replay.load(FIXTURES[0]).iter_steps(beside=True)
    next(steps)
    assert children and children[0].is_alive()
    steps.close()
    assert not children[0].is_alive()
