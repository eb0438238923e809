"""/robot_description, /tf_static and /tf of a run, as plain messages (ROS-free).

What robot_state_publisher would publish for the arm: the URDF text once (std_msgs/String,
latched), every fixed or locked joint's parent -> child transform once (/tf_static, latched),
and each controlled joint's transform at q (/tf), from `torque_control.kinematics
.LinkTransforms`. /tf is decimated in the time of the stamps: a state is turned into /tf when
its stamp is at least `TF_PERIOD_NS` after the last one that was (50 Hz: enough for a 3D view,
0.1 % of a 1 kHz recording's messages). The same rule for the sim recording, the recorder and
the plant node, so a lockstep run has /tf at the same stamps in every kind of recording.
"""

from __future__ import annotations

import os
import struct
import sys

import numpy as np
from torque_control import urdf_edit
from torque_control.kinematics import LinkTransforms

from .contract import split_ns

TF_PERIOD_NS = 20_000_000  # [ns] 50 Hz of stamp time
_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: plain CDR, little endian
_U32, _TIME = struct.Struct("<I"), struct.Struct("<iI")


def description_urdf(model) -> str:
    """The URDF text of `model` with every mesh named as ROS tools resolve it, the same on
    any machine and in any checkout (`package_uri`); a model built from XML text keeps its
    paths."""
    if not os.path.isfile(model.urdf_path):
        return model.urdf_xml
    root = urdf_edit.parse(model.urdf_xml)
    urdf_edit.absolute_mesh_paths(root, os.path.dirname(os.path.abspath(model.urdf_path)))
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if os.path.isabs(name):
            mesh.set("filename", package_uri(name))
    return urdf_edit.to_string(root)


def package_uri(path: str) -> str:
    """`package://PKG/REL` for a file inside a ROS package (the nearest directory above it
    with a package.xml: PKG is its name) or inside an installed Python package (PKG the
    top-level one, e.g. pybullet_data: add its site-packages to ROS_PACKAGE_PATH for
    Foxglove); else `file://PATH`."""
    path = os.path.abspath(path)
    python_roots = {os.path.abspath(p) for p in sys.path if p}
    directory = os.path.dirname(path)
    while directory != os.path.dirname(directory):
        parent = os.path.dirname(directory)
        if (os.path.isfile(os.path.join(directory, "package.xml"))
                or parent in python_roots and os.path.isdir(directory)):
            rel = os.path.relpath(path, directory).replace(os.sep, "/")
            return f"package://{os.path.basename(directory)}/{rel}"
        directory = parent
    return "file://" + path


def string_message(text: str) -> dict:
    return {"data": text}


def _stamp(stamp_ns: int) -> dict:
    sec, nanosec = split_ns(stamp_ns)
    return {"sec": sec, "nanosec": nanosec}


def _transform(stamp: dict, parent: str, child: str, translation, rotation) -> dict:
    x, y, z = (float(c) for c in translation)
    qx, qy, qz, qw = (float(c) for c in rotation)
    return {"header": {"stamp": stamp, "frame_id": parent}, "child_frame_id": child,
            "transform": {"translation": {"x": x, "y": y, "z": z},
                          "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}}}


def _string(out: bytearray, text: bytes) -> None:
    out += bytes(-(len(out) - 4) % 4)  # CDR aligns to the data after the encapsulation
    out += _U32.pack(len(text) + 1) + text + b"\x00"


def tf_cdr(stamp_ns: int, transforms) -> bytes:
    """A tf2_msgs/TFMessage as CDR (what rmw and mcap_ros2's encoder write, byte for byte:
    test/replay/test_foxglove_topics.py); `transforms`: (parent, child, translation (3,),
    rotation (4,) x y z w), all with the stamp `stamp_ns`; a few times faster than the
    generic encoder, which keeps a derived /tf cheap."""
    out = bytearray(_CDR_LE)
    out += _U32.pack(len(transforms))
    stamp = _TIME.pack(*split_ns(stamp_ns))
    for parent, child, translation, rotation in transforms:
        out += stamp  # 4-aligned here: every field before is a multiple of 4
        _string(out, parent.encode())
        _string(out, child.encode())
        out += bytes(-(len(out) - 4) % 8)
        out += np.asarray(translation, "<f8").tobytes() + np.asarray(rotation, "<f8").tobytes()
    return bytes(out)


class RobotFrames:
    """tf2_msgs/TFMessage of `model` as dicts (`static_message(stamp)` once, `moving_message(
    stamp, q)` per /tf; q in the model's joint order) or as CDR (`static_cdr`, `moving_cdr`)."""

    def __init__(self, model):
        self.links = LinkTransforms(model)
        self.joint_names = self.links.joints

    def static_message(self, stamp_ns: int) -> dict:
        stamp = _stamp(stamp_ns)
        return {"transforms": [_transform(stamp, t.parent, t.child, t.translation, t.rotation)
                               for t in self.links.static]}

    def static_cdr(self, stamp_ns: int) -> bytes:
        return tf_cdr(stamp_ns, [(t.parent, t.child, t.translation, t.rotation)
                                 for t in self.links.static])

    def moving_cdr(self, stamp_ns: int, q) -> bytes:
        translations, rotations = self.links.moving(q)
        return tf_cdr(stamp_ns, list(zip(self.links.parents, self.links.children,
                                         translations, rotations)))

    def moving_message(self, stamp_ns: int, q) -> dict:
        translations, rotations = self.links.moving(q)
        stamp = _stamp(stamp_ns)
        links = self.links
        return {"transforms": [_transform(stamp, parent, child, translations[i], rotations[i])
                               for i, (parent, child) in enumerate(zip(links.parents,
                                                                       links.children))]}


class TfDecimator:
    """`due(stamp_ns)`: this state becomes /tf (the first one, then one at least
    `period_ns` of stamp time after the last one that did; a re-sent stamp never)."""

    def __init__(self, period_ns: int = TF_PERIOD_NS):
        self.period_ns = period_ns
        self._next_ns: int | None = None

    def due(self, stamp_ns: int) -> bool:
        if self._next_ns is not None and stamp_ns < self._next_ns:
            return False
        self._next_ns = stamp_ns + self.period_ns
        return True
