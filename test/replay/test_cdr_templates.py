"""The nodes' per-step CDR templates (`cdr_templates`): each encode is byte for byte what
`cdr_encode` writes for the same message, what rclpy's `serialize_message` writes up to its
(uninitialized) padding, and `deserialize_message` reads back the message; for several joint
counts, frame ids and label lengths, and with a label whose length changes."""

import struct

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from torque_control_runs import array_layouts, cdr_encode, cdr_templates, contract

RNG = np.random.default_rng(11)
JOINT_COUNTS = (2, 3, 6, 7)


def joint_names(n):  # names of every length mod 4, so every padding case comes up
    return [f"arm_joint_{i}" + "x" * (i % 4) for i in range(n)]


class Padding:
    """Walks a CDR buffer as the message's schema lays it out and collects the positions of
    its alignment padding (the only bytes rclpy leaves uninitialized)."""

    def __init__(self, data: bytes):
        self.data, self.pos, self.gaps = data, 4, set()

    def align(self, n):
        while (self.pos - 4) % n:
            self.gaps.add(self.pos)
            self.pos += 1

    def u32(self):
        self.align(4)
        self.pos += 4
        return struct.unpack_from("<I", self.data, self.pos - 4)[0]

    def string(self):
        size = self.u32()
        self.pos += size

    def doubles(self):
        n = self.u32()
        if n:
            self.align(8)
        self.pos += 8 * n

    def joint_state(self):
        self.u32(), self.u32()  # stamp
        self.string()
        for _ in range(self.u32()):
            self.string()
        for _ in range(3):
            self.doubles()
        return self.done()

    def float64_multi_array(self):
        for _ in range(self.u32()):
            self.string(), self.u32(), self.u32()
        self.u32()
        self.doubles()
        return self.done()

    def done(self):
        assert self.pos == len(self.data)
        return self.gaps


def assert_same_as_rclpy(data: bytes, msg, walk):
    """`data` is rclpy's serialization of `msg` except at padding, and reads back as `msg`."""
    theirs = serialize_message(msg)
    assert len(theirs) == len(data)
    differ = {i for i, (a, b) in enumerate(zip(data, theirs)) if a != b}
    assert differ <= walk(Padding(data))
    assert deserialize_message(data, type(msg)) == msg


def joint_state_msg(names, frame_id, ns, position, velocity, effort):
    msg = JointState(name=names, position=position, velocity=velocity, effort=effort)
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = contract.split_ns(ns)
    return msg


@pytest.mark.parametrize("frame_id", ["", "a", "base_link"])
@pytest.mark.parametrize("n", JOINT_COUNTS)
def test_joint_state(n, frame_id):
    names = joint_names(n)
    template = cdr_templates.JointStateCdr(names, frame_id)
    for ns in (0, 1_000, 999_999_999, 1_000_000_000, 12_345_678_901_234):
        q, v, tau = RNG.normal(size=(3, n))
        data = template.encode(ns, q, v, tau)
        sec, nanosec = contract.split_ns(ns)
        assert data == cdr_encode.joint_state({
            "header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id},
            "name": names, "position": q, "velocity": v, "effort": tau})
        assert_same_as_rclpy(data, joint_state_msg(names, frame_id, ns, q, v, tau),
                             Padding.joint_state)


def float_array_msg(blocks, data):
    msg = Float64MultiArray(data=np.asarray(data, dtype=float).ravel().tolist())
    for label, size, stride in array_layouts.dims(blocks):
        msg.layout.dim.append(MultiArrayDimension(label=label, size=size, stride=stride))
    return msg


def layouts(n):
    names = joint_names(n)
    return {"error": array_layouts.error_blocks(names),
            "estimates": array_layouts.estimate_blocks(names, 10 * n),
            "other estimates": array_layouts.estimate_blocks(names, 4),
            "command": array_layouts.command_blocks(names) + ((contract.command_label(0), 1),)}


@pytest.mark.parametrize("kind", ["error", "estimates", "other estimates", "command"])
@pytest.mark.parametrize("n", JOINT_COUNTS)
def test_float64_multi_array(n, kind):
    blocks = layouts(n)[kind]
    template = cdr_templates.Float64MultiArrayCdr(blocks)
    for _ in range(3):
        values = RNG.normal(size=template.size)
        data = template.encode(values)
        assert data == cdr_encode.float64_multi_array(
            {"layout": array_layouts.layout(blocks), "data": values})
        assert_same_as_rclpy(data, float_array_msg(blocks, values),
                             Padding.float64_multi_array)


@pytest.mark.parametrize("n", JOINT_COUNTS)
def test_command_label_changes_length(n):
    """The command's last label names the state it answers; its length changes with the
    stamp's digits (each length mod 4 moves the data's padding), both ways."""
    joints = array_layouts.command_blocks(joint_names(n))
    template = cdr_templates.Float64MultiArrayCdr(joints + ((contract.command_label(0), 1),))
    stamps = [0, 7, 10, 999, 1_000, 99_999, 100_000, 123_456, 999_999_999, 1_000_000_000,
              1_000_000_001, 5, 12_345_678_901_234, 12_345_678_901_235, 42]
    for ns in stamps:
        label = contract.command_label(ns)
        tau = RNG.normal(size=n)
        data = template.encode(tau, label)
        blocks = joints + ((label, 1),)
        assert data == cdr_encode.float64_multi_array(
            {"layout": array_layouts.layout(blocks), "data": tau})
        msg = float_array_msg(blocks, tau)
        assert_same_as_rclpy(data, msg, Padding.float64_multi_array)
        assert contract.answered_state_ns(deserialize_message(data, Float64MultiArray).layout) \
            == ns


def test_each_encode_is_its_own_bytes():
    """A published buffer is never changed by the next step's encode."""
    template = cdr_templates.JointStateCdr(joint_names(2))
    first = template.encode(1, [1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    kept = bytes(first)
    template.encode(2, [7.0, 8.0], [9.0, 10.0], [11.0, 12.0])
    assert first == kept
    array = cdr_templates.Float64MultiArrayCdr(layouts(2)["command"])
    first = array.encode([1.0, 2.0], contract.command_label(1))
    kept = bytes(first)
    array.encode([3.0, 4.0], contract.command_label(1_000_000))
    assert first == kept


def test_a_wrong_length_is_refused():
    template = cdr_templates.JointStateCdr(joint_names(3))
    with pytest.raises(ValueError):
        template.encode(1, np.zeros(2), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError):
        cdr_templates.Float64MultiArrayCdr(layouts(3)["error"]).encode(np.zeros(3))


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901_234])
def test_clock(ns):
    sec, nanosec = contract.split_ns(ns)
    msg = Clock(clock=Time(sec=sec, nanosec=nanosec))
    assert cdr_templates.clock_cdr(ns) == serialize_message(msg)
    assert deserialize_message(cdr_templates.clock_cdr(ns), Clock) == msg
