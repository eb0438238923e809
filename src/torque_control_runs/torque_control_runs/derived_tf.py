"""/tf_static and /tf derived from a recording's /robot_description and /joint_states
(ROS-free), for a recorder on a machine without tf2_msgs, where no node can publish them live.

`on_description(data)` with the CDR of the std_msgs/String (the URDF), then `on_state(data,
log_time)` with each JointState's CDR: the model is built once, from the URDF and the joints
of the first state (the URDF's other joints locked, as the nodes' models lock them), with
/tf_static at that state's log time; /tf from the states `robot_frames.TfDecimator` picks
(50 Hz of stamp time), each at its state's log time. Per state that is not picked the cost
is one stamp read. A description that does not load, or states without the model's joints,
end the derivation with one line on stderr (the recording itself goes on).
"""

from __future__ import annotations

import sys

import numpy as np
# the decoder the MCAP writer's encoder comes with (see mcap_writer)
from mcap_ros2._dynamic import generate_dynamic
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel

from .cdr_decode import FastDecoders
from .contract import (JOINT_STATE, OFFERED_QOS, STRING, TF_MESSAGE, TF_STATIC_TOPIC,
                       TF_TOPIC)
from .msg_definitions import message_definition
from .robot_frames import RobotFrames, TfDecimator
from .stamp_clock import cdr_stamp_ns

# What robot_state_publisher offers: /tf reliable, volatile, depth 100; /tf_static latched.
TF_QOS = [dict(OFFERED_QOS, depth=100)]
TF_STATIC_QOS = [dict(OFFERED_QOS, depth=1, durability="transient_local")]


class DerivedTf:
    def __init__(self, writer):
        self.writer = writer
        self.frames: RobotFrames | None = None
        self.urdf: str | None = None
        self.failed = False
        self.decimator = TfDecimator()
        self._decode_state = FastDecoders().decoder_for(JOINT_STATE)
        self._decode_string = generate_dynamic(STRING, message_definition(STRING))[STRING]
        self._index = None
        self._names = None

    def on_description(self, data: bytes, log_time_ns: int) -> None:
        if self.urdf is not None or self.failed:
            return
        try:
            self.urdf = self._decode_string(data).data
            RobotModel(self.urdf, "robot_description")
        except (TorqueControlError, ValueError, IndexError) as exc:
            self._fail(f"cannot build the model from /robot_description: {exc}")

    def _build(self, data: bytes, log_time_ns: int) -> None:
        """The model of the URDF's movable joints that the state names."""
        try:
            names = set(self._decode_state(data).name)
            full = RobotModel(self.urdf, "robot_description")
            joints = [j for j in full.joint_names if j in names]
            model = full if len(joints) == full.n else RobotModel(
                self.urdf, "robot_description", joints)
            self.frames = RobotFrames(model)
        except (TorqueControlError, ValueError, IndexError) as exc:
            self._fail(f"no model of the /joint_states joints: {exc}")
            return
        self.writer.add_topic(TF_STATIC_TOPIC, TF_MESSAGE, TF_STATIC_QOS)
        self.writer.add_topic(TF_TOPIC, TF_MESSAGE, TF_QOS)
        stamp = cdr_stamp_ns(data) or 0
        self.writer.write_cdr(TF_STATIC_TOPIC, self.frames.static_cdr(stamp), log_time_ns)

    def on_state(self, data: bytes, log_time_ns: int) -> None:
        if self.frames is None:
            if self.urdf is None or self.failed:
                return
            self._build(data, log_time_ns)
            if self.frames is None:
                return
        stamp = cdr_stamp_ns(data)
        if stamp is None or not self.decimator.due(stamp):
            return
        try:
            msg = self._decode_state(data)
            if msg.name != self._names:
                self._names = list(msg.name)
                self._index = [self._names.index(j) for j in self.frames.joint_names]
            q = np.asarray(msg.position, dtype=float)[self._index]
        except ValueError as exc:
            self._fail(f"/joint_states without the model's joints ({exc})")
            return
        self.writer.write_cdr(TF_TOPIC, self.frames.moving_cdr(stamp, q), log_time_ns)

    def _fail(self, why: str) -> None:
        self.failed, self.frames, self.urdf = True, None, None
        print(f"recorder: no /tf derived: {why}", file=sys.stderr)
