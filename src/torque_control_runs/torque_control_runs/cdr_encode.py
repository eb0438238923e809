"""CDR (little endian, XCDR1) encoding of the messages the ROS-free writer writes: JointState,
Float64MultiArray, JointTrajectory, String, byte for byte as mcap_ros2's encoder (padding
zeroed) and read back by rclpy's `deserialize_message` as the same message (test/replay/
test_cdr_encode.py; rclpy's own `serialize_message` leaves its padding uninitialized). A
message is given as a dict or an object with the message's field names; arrays as lists or
numpy arrays.
"""

from __future__ import annotations

import struct

import numpy as np

from .msg_definitions import normalize_type

_HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def _get(msg, name: str, default=None):
    if isinstance(msg, dict):
        return msg.get(name, default)
    return getattr(msg, name, default)


class _Cdr:
    __slots__ = ("out",)

    def __init__(self):
        self.out = bytearray(_HEADER)

    def align(self, n: int) -> None:
        self.out += b"\0" * (-(len(self.out) - 4) % n)

    def u32(self, value: int) -> None:
        self.align(4)
        self.out += _U32.pack(value)

    def stamp(self, stamp) -> None:
        self.align(4)
        self.out += _STAMP.pack(int(_get(stamp, "sec", 0)), int(_get(stamp, "nanosec", 0)))

    def string(self, text: str) -> None:
        data = text.encode()
        self.u32(len(data) + 1)
        self.out += data + b"\0"

    def strings(self, texts) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def doubles(self, values) -> None:
        data = np.ascontiguousarray(values if values is not None else [], dtype="<f8")
        self.u32(data.size)
        if data.size:
            self.align(8)
            self.out += data.tobytes()

    def header(self, header) -> None:
        self.stamp(_get(header, "stamp", {}))
        self.string(_get(header, "frame_id", ""))

    def done(self) -> bytes:
        return bytes(self.out)


def joint_state(msg) -> bytes:
    cdr = _Cdr()
    cdr.header(_get(msg, "header", {}))
    cdr.strings(_get(msg, "name", []))
    for name in ("position", "velocity", "effort"):
        cdr.doubles(_get(msg, name))
    return cdr.done()


def float64_multi_array(msg) -> bytes:
    cdr = _Cdr()
    layout = _get(msg, "layout", {})
    dims = _get(layout, "dim", [])
    cdr.u32(len(dims))
    for dim in dims:
        cdr.string(_get(dim, "label", ""))
        cdr.u32(int(_get(dim, "size", 0)))
        cdr.u32(int(_get(dim, "stride", 0)))
    cdr.u32(int(_get(layout, "data_offset", 0)))
    cdr.doubles(_get(msg, "data"))
    return cdr.done()


def joint_trajectory(msg) -> bytes:
    cdr = _Cdr()
    cdr.header(_get(msg, "header", {}))
    cdr.strings(_get(msg, "joint_names", []))
    points = _get(msg, "points", [])
    cdr.u32(len(points))
    for point in points:
        for name in ("positions", "velocities", "accelerations", "effort"):
            cdr.doubles(_get(point, name))
        cdr.stamp(_get(point, "time_from_start", {}))
    return cdr.done()


def string(msg) -> bytes:
    cdr = _Cdr()
    cdr.string(_get(msg, "data", ""))
    return cdr.done()


ENCODERS = {"sensor_msgs/msg/JointState": joint_state,
            "std_msgs/msg/Float64MultiArray": float64_multi_array,
            "trajectory_msgs/msg/JointTrajectory": joint_trajectory,
            "std_msgs/msg/String": string}


def encoder_for(msg_type: str):
    """The encoder of a type, or a one-line error naming the types there are."""
    encoder = ENCODERS.get(normalize_type(msg_type, ""))
    if encoder is None:
        raise ValueError(f"no CDR encoder for {msg_type}; the ROS-free writer encodes "
                         f"{', '.join(sorted(ENCODERS))} (write others as CDR bytes)")
    return encoder
