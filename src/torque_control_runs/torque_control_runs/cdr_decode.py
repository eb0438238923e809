"""Fast CDR decoding of the fixed-layout per-step streams (JointState, Float64MultiArray),
ROS-free and self-contained: objects like mcap_ros2's decoder gives (SimpleNamespace, lists
for arrays). Bytes that do not parse whole raise; the reader then uses mcap_ros2's decoder.
(mcap_ros2's per-field decoding was most of a replay's load time.)
"""

from __future__ import annotations

import struct
from types import SimpleNamespace

import numpy as np

from torque_control.errors import TorqueControlError

from .msg_definitions import normalize_type


class Time(SimpleNamespace):
    pass


class Header(SimpleNamespace):
    pass


class JointState(SimpleNamespace):
    pass


class MultiArrayDimension(SimpleNamespace):
    pass


class MultiArrayLayout(SimpleNamespace):
    pass


class Float64MultiArray(SimpleNamespace):
    pass


_U32 = struct.Struct("<I")
# A point's time [s] is stamp_ns(time_from_start) * 1e-9 (`contract.stamp_ns`), everywhere
_NS = 1_000_000_000
_STAMP = struct.Struct("<iI")
_LITTLE_ENDIAN_CDR = (b"\x00\x01", b"\x00\x03")
_ENCAPSULATIONS = (0x0100, 0x0300)  # the same two bytes read as a little-endian u16


class _Cdr:
    __slots__ = ("data", "pos")

    def __init__(self, data: bytes):
        if data[:2] not in _LITTLE_ENDIAN_CDR:
            raise ValueError("not little-endian CDR")
        self.data, self.pos = data, 4

    def u32(self) -> int:
        self.pos += -(self.pos - 4) % 4
        (value,) = _U32.unpack_from(self.data, self.pos)
        self.pos += 4
        return value

    def string(self) -> str:
        n = self.u32()
        start = self.pos
        self.pos += n
        if n < 1 or self.pos > len(self.data) or self.data[self.pos - 1] != 0:
            raise ValueError("bad string")
        return self.data[start:self.pos - 1].decode()

    def doubles(self) -> list:
        n = self.u32()
        if n:
            self.pos += -(self.pos - 4) % 8
        start = self.pos
        self.pos += 8 * n
        if self.pos > len(self.data):
            raise ValueError("short array")
        return list(struct.unpack_from(f"<{n}d", self.data, start))

    def done(self) -> None:
        if len(self.data) - self.pos >= 4:  # CDR pads the end to 4 bytes, nothing more
            raise ValueError("bytes left")


def _header(cdr: _Cdr) -> Header:
    sec, nanosec = _STAMP.unpack_from(cdr.data, 4)
    cdr.pos = 12
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=cdr.string())


class _JointStateDecoder:
    """Decodes JointState; the frame_id and names of the last message are kept (a run sends
    the same joints every step), per decoder."""

    def __init__(self):
        self._block = b""     # the last frame_id + name block, as bytes
        self._known = None    # and its (frame_id, names)

    def __call__(self, data: bytes) -> JointState:
        cdr = _Cdr(data)
        sec, nanosec = _STAMP.unpack_from(data, 4)
        if self._known is not None and data.startswith(self._block, 12):
            cdr.pos = 12 + len(self._block)
            frame_id, names = self._known[0], list(self._known[1])
        else:
            cdr.pos = 12
            frame_id = cdr.string()
            names = [cdr.string() for _ in range(cdr.u32())]
            self._block, self._known = data[12:cdr.pos], (frame_id, tuple(names))
        header = Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)
        msg = JointState(header=header, name=names, position=cdr.doubles(),
                         velocity=cdr.doubles(), effort=cdr.doubles())
        cdr.done()
        return msg


def _float64_multi_array(data: bytes) -> Float64MultiArray:
    cdr = _Cdr(data)
    dims = []
    for _ in range(cdr.u32()):
        label = cdr.string()
        dims.append(MultiArrayDimension(label=label, size=cdr.u32(), stride=cdr.u32()))
    layout = MultiArrayLayout(dim=dims, data_offset=cdr.u32())
    msg = Float64MultiArray(layout=layout, data=cdr.doubles())
    cdr.done()
    return msg


class FastDecoders:
    """The fast decoders of one reader: `decoder_for(type)` or None for other types."""

    def __init__(self):
        self._decoders = {"sensor_msgs/msg/JointState": _JointStateDecoder(),
                          "std_msgs/msg/Float64MultiArray": _float64_multi_array}

    def decoder_for(self, msg_type: str):
        return self._decoders.get(normalize_type(msg_type, ""))


# --- per-step streams as numpy arrays (the replays: no message objects) ------------------
def _doubles_at(data: bytes, pos: int) -> tuple[np.ndarray, int]:
    """The float64 sequence whose count is at `pos` (unaligned), as a new array; its end."""
    pos += -(pos - 4) % 4
    (n,) = _U32.unpack_from(data, pos)
    pos += 4
    if n:
        pos += -(pos - 4) % 8
    end = pos + 8 * n
    if end > len(data):
        raise ValueError("short array")
    return np.frombuffer(data, "<f8", n, pos).copy(), end


def float64_array_data(data: bytes, label_prefix: bytes = b"") -> tuple:
    """A Float64MultiArray's (`data`, the rest of the last dim label that starts with
    `label_prefix` or None); ValueError where the bytes do not parse whole."""
    if data[:2] not in _LITTLE_ENDIAN_CDR:
        raise ValueError("not little-endian CDR")
    label = None
    try:
        (dims,) = _U32.unpack_from(data, 4)
        pos = 8
        for _ in range(dims):
            (n,) = _U32.unpack_from(data, pos)
            if label_prefix and data.startswith(label_prefix, pos + 4):
                label = data[pos + 4 + len(label_prefix):pos + 3 + n]
            pos += 4 + n
            pos += -(pos - 4) % 4 + 8  # size, stride
        values, end = _doubles_at(data, pos + 4)  # after data_offset
    except struct.error:
        raise ValueError("short array") from None
    if len(data) - end >= 4:
        raise ValueError("bytes left")
    return values, label


class Float64ArrayData:
    """`float64_array_data(data)[0]` of one stream, its layout learned once: a message of the
    same length whose dims count, label lengths and data count (one struct read, with the
    encapsulation) are the learned ones is read at the learned offset."""

    def __init__(self):
        self._fast = None  # (length, head struct's unpack, its expected values, count, start)

    def __call__(self, data: bytes) -> np.ndarray:
        fast = self._fast
        if fast is not None and len(data) == fast[0]:
            if fast[1](data) == fast[2]:
                return np.frombuffer(data, "<f8", fast[3], fast[4]).copy()
        values = float64_array_data(data)[0]
        self._learn(data, values.size)
        return values

    def _learn(self, data: bytes, count: int) -> None:
        if not count:
            return
        (dims,) = _U32.unpack_from(data, 4)
        at, pos = [4], 8  # the u32 fields that place the data: dims, label lengths, count
        for _ in range(dims):
            at.append(pos)
            pos += 4 + _U32.unpack_from(data, pos)[0]
            pos += -(pos - 4) % 4 + 8  # size, stride
        at.append(pos + 4)  # after data_offset (4-aligned already)
        start = pos + 8 + (-(pos + 8 - 4) % 8)
        form, cur = "<H", 2
        for offset in at:
            form, cur = form + f"{offset - cur}xI", offset + 4
        head = struct.Struct(form)
        self._fast = (len(data), head.unpack_from, head.unpack_from(data), count, start)


class JointStateArrays:
    """A JointState's (stamp [ns], names, position, velocity, effort) as arrays; the frame_id
    and names of the last message are kept (a stream sends the same joints every step), and
    so is its layout when position, velocity, effort all have n = len(names) values (the
    common case): a message of the same length and names block is then checked with one
    struct read (encapsulation, stamp, the three counts) and its arrays are one float64
    block (after the 8-aligned position data each next count and its padding fill 8 bytes).
    """

    def __init__(self):
        self._block = b""
        self._names = None
        self._fast = None  # (length, head struct's unpack, counts, block size, start, n)

    def __call__(self, data: bytes) -> tuple:
        fast = self._fast
        if fast is not None and len(data) == fast[0] and data.startswith(self._block, 12):
            head = fast[1](data)
            if head[3:] == fast[2] and head[0] in _ENCAPSULATIONS:
                block = np.frombuffer(data, "<f8", fast[3], fast[4]).copy()
                n = fast[5]
                return (head[1] * 1_000_000_000 + head[2], self._names, block[:n],
                        block[n + 1:2 * n + 1], block[2 * n + 2:])
        return self._read(data)

    def _read(self, data: bytes) -> tuple:
        if data[:2] not in _LITTLE_ENDIAN_CDR:
            raise ValueError("not little-endian CDR")
        try:
            sec, nanosec = _STAMP.unpack_from(data, 4)
            if self._names is not None and data.startswith(self._block, 12):
                pos = 12 + len(self._block)
            else:
                cdr = _Cdr(data)
                cdr.pos = 12
                cdr.string()
                names = tuple(cdr.string() for _ in range(cdr.u32()))
                self._block, self._names, pos = data[12:cdr.pos], names, cdr.pos
                self._fast = None
            counts_at, arrays = [], []
            for _ in range(3):  # position, velocity, effort
                counts_at.append(pos + (-(pos - 4) % 4))
                values, pos = _doubles_at(data, pos)
                arrays.append(values)
        except struct.error:
            raise ValueError("short message") from None
        if len(data) - pos >= 4:
            raise ValueError("bytes left")
        self._learn(len(data), counts_at, arrays)
        return (sec * 1_000_000_000 + nanosec, self._names, *arrays)

    def _learn(self, length: int, counts_at: list, arrays: list) -> None:
        """The fast layout of a message of this length, when its three arrays are n long."""
        n = len(self._names)
        if not n or any(len(a) != n for a in arrays):
            return
        starts = [at + 4 + (-at % 8) for at in counts_at]  # (at + 4 - 4) % 8: origin 4
        if any(starts[k + 1] != starts[k] + 8 * (n + 1) or counts_at[k + 1] != starts[k]
               + 8 * n for k in range(2)):
            return
        gaps = [counts_at[0] - 12, counts_at[1] - counts_at[0] - 4,
                counts_at[2] - counts_at[1] - 4]
        head = struct.Struct("<H2xiI{}xI{}xI{}xI".format(*gaps))
        self._fast = (length, head.unpack_from, (n, n, n), 3 * n + 2, starts[0], n)


# --- trajectory_msgs/JointTrajectory as arrays ------------------------------------------
_POINT_FIELDS = ("positions", "velocities", "accelerations", "effort")


def _point_layout(cdr: _Cdr) -> tuple[list, int, int]:
    """One JointTrajectoryPoint read at cdr.pos: ([(count offset, count, data offset)] per
    sequence, time_from_start offset, end offset)."""
    fields = []
    for _ in _POINT_FIELDS:
        count_at = cdr.pos + (-(cdr.pos - 4) % 4)
        start = cdr.pos
        cdr.pos = start
        n = cdr.u32()
        if n:
            cdr.pos += -(cdr.pos - 4) % 8
        fields.append((count_at, n, cdr.pos))
        cdr.pos += 8 * n
    cdr.pos += -(cdr.pos - 4) % 4
    time_at = cdr.pos
    cdr.pos += 8
    if cdr.pos > len(cdr.data):
        raise ValueError("short point")
    return fields, time_at, cdr.pos


def trajectory_point_arrays(data: bytes, check_count=None):
    """The one JointTrajectory reader (the controller's intake and the replays): its CDR
    bytes as (stamp (sec, nanosec), joint_names, times [s], positions, velocities,
    accelerations), the last three (N, width) arrays read with strided numpy views (no
    per-point Python). `check_count(N)` is called with the number of points before they are
    read (a size limit). Raises TorqueControlError for a ragged point (one whose sizes are
    not point 0's), ValueError for bytes too short for what they announce (bytes after the
    last point are ignored: rclpy's serialize_message leaves some)."""
    try:
        return _point_arrays(data, check_count)
    except (struct.error, IndexError, UnicodeDecodeError) as exc:
        raise ValueError(f"not a whole JointTrajectory ({exc})") from None


def _point_arrays(data: bytes, check_count):
    cdr = _Cdr(data)
    header = _header(cdr)
    stamp = (header.stamp.sec, header.stamp.nanosec)
    names = [cdr.string() for _ in range(cdr.u32())]
    count = cdr.u32()
    if check_count is not None:
        check_count(count)
    if count == 0:
        return stamp, names, np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0))
    head = _point_layout(cdr)  # point 0 alone: from point 1 on the layouts repeat
    layouts = [_point_layout(cdr)] if count > 1 else []
    if count > 2 and (layouts[0][2] - head[2]) % 8:
        layouts.append(_point_layout(cdr))  # phases alternate: period of two points
    starts = [head[2]] + ([layouts[0][2]] if len(layouts) == 2 else [])
    period = layouts[-1][2] - head[2] if layouts else 0
    buffer = np.frombuffer(data, dtype=np.uint8)

    def column(offset, dtype, shape, rows):
        return np.ndarray(shape=(rows, *shape), dtype=dtype, buffer=buffer, offset=offset,
                          strides=(period, *([8] if shape else [])))

    sizes = [n for _, n, _ in head[0]]
    phases = [(phase, len(range(phase, count - 1, len(layouts))), layout)
              for phase, layout in enumerate(layouts)]
    _refuse_ragged(data, sizes, phases, column, period)
    for (phase, rows, (_, _, end)), start in zip(phases, starts):
        if start + (rows - 1) * period + (end - start) > len(data):
            raise ValueError("short trajectory")
    out = {}
    for k, name in enumerate(_POINT_FIELDS[:3]):
        rows = np.empty((count, sizes[k]))
        rows[0] = np.frombuffer(data, "<f8", sizes[k], head[0][k][2])
        for phase, n_rows, (fields, _, _) in phases:
            rows[1 + phase::len(phases)] = column(fields[k][2], "<f8", (sizes[k],), n_rows)
        out[name] = rows
    times = np.empty(count)
    sec, nanosec = _STAMP.unpack_from(data, head[1])
    times[0] = (sec * _NS + nanosec) * 1e-9
    for phase, rows, (_, time_at, _) in phases:
        times[1 + phase::len(phases)] = (column(time_at, "<i4", (), rows).astype(np.int64)
                                         * _NS + column(time_at + 4, "<u4", (), rows)) * 1e-9
    return stamp, names, times, out["positions"], out["velocities"], out["accelerations"]


def _refuse_ragged(data: bytes, sizes: list, phases: list, column, period: int) -> None:
    """Raise TorqueControlError naming the first point whose sizes are not point 0's (up to
    it the layout repeats, so its counts are read where they are)."""
    first = None
    for phase, rows, (fields, _, _) in phases:
        for field, ((count_at, _, _), size) in enumerate(zip(fields, sizes)):
            room = len(data) - count_at - 4  # the rows whose count is in the bytes
            readable = min(rows, room // period + 1) if room >= 0 else 0
            counts = column(count_at, "<u4", (), readable)
            off = np.flatnonzero(counts != size)
            if off.size:
                point = 1 + phase + int(off[0]) * len(phases)
                if first is None or (point, field) < first[:2]:
                    first = (point, field, int(counts[off[0]]))
    if first is not None:
        point, field, got = first
        raise TorqueControlError(f"trajectory {_POINT_FIELDS[field]}: point {point} has {got} "
                                 f"values, point 0 has {sizes[field]} (a ragged point: every "
                                 "point needs as many as point 0)")
