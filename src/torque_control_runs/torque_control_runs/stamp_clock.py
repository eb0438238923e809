"""The recorder's log time under the `stamps` time base (ROS-free): the run's time as its own
messages tell it, the latest /joint_states stamp the recorder has taken (the latest /clock
when it records no states; 0 before the first: a simulated run starts at sim time 0). A
/joint_states message is so logged at its own stamp, the controller's answers to it at that
stamp too (or the next step's, when the recorder takes the next state first), and nothing
runs backwards. Reading a stamp costs one
struct unpack of the received CDR bytes; nothing is deserialized.
"""

from __future__ import annotations

import struct

from .contract import NS

_STAMP = {b"\x00\x01": struct.Struct("<iI"), b"\x00\x00": struct.Struct(">iI")}  # CDR LE, BE


def cdr_stamp_ns(data: bytes) -> int | None:
    """The stamp of a message that starts with a builtin_interfaces/Time (rosgraph_msgs/
    Clock, or the std_msgs/Header of a JointState), from its CDR bytes; None if unreadable."""
    layout = _STAMP.get(bytes(data[:2]))
    if layout is None or len(data) < 12:
        return None
    sec, nanosec = layout.unpack_from(data, 4)
    return sec * NS + nanosec


def cdr_event_node(data: bytes) -> str | None:
    """The `node` of an rcl_interfaces/ParameterEvent (a Time, then that string) from its
    CDR bytes; None if unreadable."""
    order = {b"\x00\x01": "<", b"\x00\x00": ">"}.get(bytes(data[:2]))
    if order is None or len(data) < 16:
        return None
    (size,) = struct.unpack_from(order + "I", data, 12)
    if size < 1 or len(data) < 16 + size:
        return None
    return bytes(data[16:15 + size]).decode("utf-8", "replace")  # without the NUL


class StampClock:
    """`take(data)` for every /clock and /joint_states message taken, `now()` the log time."""

    def __init__(self):
        self.ns = 0

    def take(self, data: bytes) -> None:
        stamp = cdr_stamp_ns(data)
        if stamp is not None and stamp > self.ns:
            self.ns = stamp

    def now(self) -> int:
        return self.ns
