"""The ROS-free writer's CDR encoders (`cdr_encode`): rclpy reads back what they write as the
message they were given, and mcap_ros2's decoder does too, for every field size and
alignment case (empty sequences, strings of every length mod 4)."""

import numpy as np
import pytest
from mcap_ros2.decoder import DecoderFactory
from mcap.records import Schema
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from torque_control_runs import cdr_encode
from torque_control_runs.msg_definitions import message_definition
from trajectory_msgs.msg import JointTrajectory

RNG = np.random.default_rng(7)
CASES = [(frame_id, n) for frame_id in ("", "a", "ab", "abc", "abcd") for n in (0, 1, 2, 3, 7)]


def mcap_decoded(msg_type: str, data: bytes):
    schema = Schema(id=1, name=msg_type, encoding="ros2msg",
                    data=message_definition(msg_type).encode())
    return DecoderFactory().decoder_for("cdr", schema)(data)


def header(frame_id):
    return {"stamp": {"sec": 3, "nanosec": 5}, "frame_id": frame_id}


@pytest.mark.parametrize("frame_id, n", CASES)
def test_joint_state(frame_id, n):
    msg = {"header": header(frame_id), "name": [f"j{i}" * (i + 1) for i in range(n)],
           "position": RNG.normal(size=n), "velocity": RNG.normal(size=n).tolist(),
           "effort": [] if n % 2 else RNG.normal(size=n)}
    data = cdr_encode.joint_state(msg)
    for back in (deserialize_message(data, JointState),
                 mcap_decoded("sensor_msgs/msg/JointState", data)):
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (3, 5)
        assert back.header.frame_id == frame_id and list(back.name) == msg["name"]
        for name in ("position", "velocity", "effort"):
            np.testing.assert_array_equal(np.asarray(getattr(back, name)), msg[name])


@pytest.mark.parametrize("labels", [[], ["x"], ["lbr_iiwa_joint_1,lbr", "state_ns:123456"]])
@pytest.mark.parametrize("n", [0, 1, 7])
def test_float64_multi_array(labels, n):
    msg = {"layout": {"dim": [{"label": label, "size": n, "stride": 2 * n}
                              for label in labels], "data_offset": 2},
           "data": RNG.normal(size=n)}
    data = cdr_encode.float64_multi_array(msg)
    for back in (deserialize_message(data, Float64MultiArray),
                 mcap_decoded("std_msgs/msg/Float64MultiArray", data)):
        assert [(d.label, d.size, d.stride) for d in back.layout.dim] == [
            (label, n, 2 * n) for label in labels]
        assert back.layout.data_offset == 2
        np.testing.assert_array_equal(np.asarray(back.data), msg["data"])


@pytest.mark.parametrize("frame_id, n", CASES)
def test_joint_trajectory(frame_id, n):
    points = [{"positions": RNG.normal(size=n), "velocities": [] if k == 1 else
               RNG.normal(size=n), "accelerations": RNG.normal(size=n), "effort": [],
               "time_from_start": {"sec": k, "nanosec": 7 * k}} for k in range(3)]
    msg = {"header": header(frame_id), "joint_names": [f"j{i}" for i in range(n)],
           "points": points}
    back = deserialize_message(cdr_encode.joint_trajectory(msg), JointTrajectory)
    assert list(back.joint_names) == msg["joint_names"] and len(back.points) == 3
    for got, want in zip(back.points, points):
        for name in ("positions", "velocities", "accelerations", "effort"):
            np.testing.assert_array_equal(np.asarray(getattr(got, name)), want[name])
        assert (got.time_from_start.sec, got.time_from_start.nanosec) == (
            want["time_from_start"]["sec"], want["time_from_start"]["nanosec"])


@pytest.mark.parametrize("text", ["", "a", "ab", "abc", "<robot name='x'/>"])
def test_string(text):
    assert deserialize_message(cdr_encode.string({"data": text}), String).data == text


def test_an_unknown_type_is_one_line():
    with pytest.raises(ValueError, match="no CDR encoder for geometry_msgs/msg/Pose"):
        cdr_encode.encoder_for("geometry_msgs/msg/Pose")
