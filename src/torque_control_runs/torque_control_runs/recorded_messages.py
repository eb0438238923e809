"""A recorded message's content as the step stream needs it (ROS-free): read at its offsets
by `cdr_decode` when its schema is the installed one and the bytes parse whole, else
decoded by the channel's decoder (mcap_ros2's). `Channel` is what a message's handler
knows of its channel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .cdr_decode import JointStateArrays, float64_array_data, trajectory_point_arrays
from .contract import COMMAND_STATE_LABEL, FLOAT_ARRAY, JOINT_STATE, answered_state_ns, stamp_ns

# rcl_interfaces/ParameterValue type -> field holding the value
_VALUE_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
                 5: "byte_array_value", 6: "bool_array_value", 7: "integer_array_value",
                 8: "double_array_value", 9: "string_array_value"}


def parameter_value(parameter_value):
    name = _VALUE_FIELDS.get(parameter_value.type)
    value = getattr(parameter_value, name) if name else None
    return list(value) if isinstance(value, (list, tuple, np.ndarray)) else value


@dataclass(frozen=True)
class Channel:
    """What a message's handler knows of its channel: the fallbacks decode with it."""
    topic: str
    type: str
    installed: bool   # its schema is the installed definition (cdr_decode reads it)
    decoder: Callable  # CDR bytes -> message (mcap_ros2's, or the fast one)
    arrays: Callable | None = None  # a Float64MultiArray's data (`Float64ArrayData`)


def read_trajectory(ch: Channel, data: bytes):
    """The trajectory as the controller node reads it (`cdr_decode.trajectory_point_arrays`:
    (stamp, joint names, times, positions, velocities, accelerations)), else decoded."""
    if ch.installed:
        try:
            return trajectory_point_arrays(data)
        except ValueError:
            pass
    return ch.decoder(data)


def read_array(ch: Channel, data: bytes) -> np.ndarray:
    """A recorded Float64MultiArray's data: read at its offsets (`cdr_decode`) when its schema
    is the installed one and the bytes parse whole, else decoded."""
    if ch.installed and ch.type == FLOAT_ARRAY:
        try:
            return ch.arrays(data) if ch.arrays is not None else float64_array_data(data)[0]
        except ValueError:
            pass
    return np.asarray(ch.decoder(data).data, dtype=float)


_LABEL = COMMAND_STATE_LABEL.encode()


def read_command(ch: Channel, data: bytes) -> tuple[np.ndarray, int | None]:
    """A recorded command's torques and the stamp [ns] of the state it answers (its layout's
    `state_ns:` label; None without one)."""
    if ch.installed and ch.type == FLOAT_ARRAY:
        try:
            values, label = float64_array_data(data, _LABEL)
            return values, (int(label) if label and label.isdigit() else None)
        except ValueError:
            pass
    msg = ch.decoder(data)
    return np.asarray(msg.data, dtype=float), answered_state_ns(msg.layout)


def read_joint_state(ch: Channel, data: bytes, arrays: JointStateArrays) -> tuple:
    """(stamp [ns], names, position, velocity, effort) of a recorded JointState."""
    if ch.installed and ch.type == JOINT_STATE:
        try:
            return arrays(data)
        except ValueError:
            pass
    msg = ch.decoder(data)
    return (stamp_ns(msg.header.stamp), tuple(msg.name), np.asarray(msg.position, float),
            np.asarray(msg.velocity, float), np.asarray(msg.effort, float))



def parameter_changes(msg) -> dict:
    return {p.name: parameter_value(p.value)
            for p in list(msg.new_parameters) + list(msg.changed_parameters)}
