"""The per-step messages of the nodes as CDR bytes refilled in place (ROS-free): a template
per topic, encoded once by `cdr_encode` (names, frame_id, layout and array lengths fixed),
into which each step writes only the stamp, the float arrays and a label, at offsets found
once. `Publisher.publish(bytes)` publishes them raw: no Python message to fill and no
serialization per step (an encode costs 0.3-1.2 us; in a recorded lockstep run each publish
took 13-31 us less CPU as bytes, the controller's state callback 82 us and the plant's state
publish 52 us less, medians of 6 runs). Each `encode` returns exactly what `cdr_encode` writes
for that message (test/replay/test_cdr_templates.py: and rclpy's `deserialize_message` reads
back the same message).
"""

from __future__ import annotations

import struct

import numpy as np

from . import cdr_encode
from .array_layouts import dims
from .contract import split_ns

_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: plain CDR, little endian
_U32, _TIME = struct.Struct("<I"), struct.Struct("<iI")
_CLOCK = struct.Struct("<4siI")  # rosgraph_msgs/Clock: the encapsulation, then its Time
# Written where a template's refilled parts go, then looked up: byte patterns that a UTF-8
# name, a size, stride or count cannot contain (UTF-8 has no byte fe or ff).
_STAMP_MARK = (-0x01020305, 0xFAFBFCFD)  # bytes fb fc fd fe, fd fc fb fa


def _float_marks(field: int, n: int) -> np.ndarray:
    """n float64 whose bytes are fe ef <field> <i, 4 bytes> ff: unique to field and entry."""
    words = [(0xFF << 56) | (i << 24) | (field << 16) | 0xEFFE for i in range(n)]
    return np.array(words, dtype="<u8").view("<f8")


def _find(data: bytes, pattern: bytes, what: str) -> int:
    at = data.find(pattern)
    if at < 0 or data.find(pattern, at + 1) >= 0:  # a bug here: never a wrong offset
        raise ValueError(f"CDR template: {what} not found exactly once")
    return at


class _Template:
    """One encoded message (`buf`), with a float64 view per refilled array and the stamp's
    offset (None: the message has no stamp)."""

    def __init__(self, data: bytes, arrays, stamp: bool = False):
        self.buf = bytearray(data)
        self.stamp_at = _find(data, _TIME.pack(*_STAMP_MARK), "the stamp") if stamp else None
        self.views = []
        for field, n in enumerate(arrays):
            at = _find(data, _float_marks(field, n).tobytes(), f"array {field}") if n else 4
            if (at - 4) % 8:
                raise ValueError(f"CDR template: array {field} not 8-aligned")
            view = np.frombuffer(self.buf, dtype="<f8", count=n, offset=at)
            view[:] = 0.0
            self.views.append(view)
        if stamp:
            _TIME.pack_into(self.buf, self.stamp_at, 0, 0)

    def set_stamp(self, stamp_ns: int) -> None:
        _TIME.pack_into(self.buf, self.stamp_at, *split_ns(stamp_ns))


class JointStateCdr:
    """sensor_msgs/JointState with fixed `names` and `frame_id`, n = len(names) entries in each
    of position, velocity, effort: `encode(stamp_ns, position, velocity, effort)` is
    `cdr_encode.joint_state` of that message."""

    def __init__(self, names, frame_id: str = ""):
        self.names = [str(name) for name in names]
        n = len(self.names)
        marked = {"header": {"stamp": dict(zip(("sec", "nanosec"), _STAMP_MARK)),
                             "frame_id": frame_id}, "name": self.names}
        for field, name in enumerate(("position", "velocity", "effort")):
            marked[name] = _float_marks(field, n)
        self._template = _Template(cdr_encode.joint_state(marked), (n, n, n), stamp=True)
        self._position, self._velocity, self._effort = self._template.views

    def encode(self, stamp_ns: int, position, velocity, effort) -> bytes:
        """The message's CDR; each array of n values (else ValueError)."""
        self._template.set_stamp(stamp_ns)
        self._position[:] = position
        self._velocity[:] = velocity
        self._effort[:] = effort
        return bytes(self._template.buf)


class Float64MultiArrayCdr:
    """std_msgs/Float64MultiArray with a fixed layout: `blocks` (label, size) per dimension
    as `array_layouts` gives them (strides derived, data_offset 0), data of the product of
    the sizes. `encode(data)` is `cdr_encode.float64_multi_array` of that message;
    `encode(data, label)` with the last dimension's label replaced (the command's
    `contract.command_label`): written in place while its length stays, the template is
    made again when it changes."""

    def __init__(self, blocks):
        self.dims = dims(blocks)
        if not self.dims:
            raise ValueError("Float64MultiArrayCdr: at least one dimension")
        self.size = self.dims[0][2]  # the first stride: the product of all sizes
        self._label = self.dims[-1][0]
        self._build(len(self._label.encode()))

    def _build(self, label_bytes: int) -> None:
        """The template whose last label has `label_bytes` bytes (UTF-8)."""
        def encoded(last_label: str) -> bytes:
            layout = [{"label": label, "size": size, "stride": stride}
                      for label, size, stride in self.dims[:-1]]
            layout.append({"label": last_label, "size": self.dims[-1][1],
                           "stride": self.dims[-1][2]})
            return cdr_encode.float64_multi_array(
                {"layout": {"dim": layout, "data_offset": 0},
                 "data": _float_marks(0, self.size)})

        # the label's bytes: where two labels of that length differ in every byte
        data, other = encoded("a" * label_bytes), encoded("b" * label_bytes)
        differ = [i for i, (x, y) in enumerate(zip(data, other)) if x != y]
        self._label_at = differ[0] if differ else 4
        if len(data) != len(other) or differ != list(range(self._label_at,
                                                            self._label_at + label_bytes)):
            raise ValueError("CDR template: the last label not found")
        self._label_bytes = label_bytes
        self._template = _Template(data, (self.size,))
        self._data = self._template.views[0]
        self._write_label(self._label.encode())

    def _write_label(self, label: bytes) -> None:
        self._template.buf[self._label_at:self._label_at + len(label)] = label

    def encode(self, data, label: str | None = None) -> bytes:
        """The message's CDR; `data` of `size` values (else ValueError)."""
        if label is not None and label != self._label:
            raw = label.encode()
            self._label = label
            if len(raw) == self._label_bytes:
                self._write_label(raw)
            else:
                self._build(len(raw))
        self._data[:] = data
        return bytes(self._template.buf)


def clock_cdr(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock of `stamp_ns` as CDR."""
    return _CLOCK.pack(_CDR_LE, *split_ns(stamp_ns))
