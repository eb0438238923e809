"""Link transforms for /tf and /tf_static as robot_state_publisher publishes them (translation
[m], quaternion x, y, z, w): fixed and locked joints static, controlled ones from one forward
kinematics pass on a Data of their own."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import urdf_edit
from .errors import ModelError


@dataclass(frozen=True)
class Transform:
    """parent link -> child link through `joint`; rotation (x, y, z, w)."""

    joint: str
    parent: str
    child: str
    translation: np.ndarray
    rotation: np.ndarray


def urdf_joints(urdf_xml: str) -> list[tuple[str, str, str, str]]:
    """(name, type, parent link, child link) of every joint, in URDF order."""
    root = urdf_edit.parse(urdf_xml)
    return [(j.get("name"), j.get("type"), j.find("parent").get("link"),
             j.find("child").get("link")) for j in root.findall("joint")]


class LinkTransforms:
    """`static` (Transform tuple) and `moving(q) -> (translations (k, 3), rotations (k, 4))`
    for the controlled `joints`; the returned arrays are reused by the next call."""

    def __init__(self, model):
        self._model = model.model
        self._data = self._model.createData()
        frames = {}
        for name, _type, parent, child in urdf_joints(model.urdf_xml):
            for link in (parent, child):
                if link not in frames:
                    if not self._model.existFrame(link, pin.BODY):
                        raise ModelError(f"{model.urdf_path}: link {link} is not in the model")
                    frames[link] = self._model.getFrameId(link, pin.BODY)
        joints = {name: (parent, child) for name, _t, parent, child in urdf_joints(model.urdf_xml)}
        missing = [j for j in model.joint_names if j not in joints]
        if missing:
            raise ModelError(f"{model.urdf_path}: joint(s) {missing} not in the URDF")
        self.joints = tuple(model.joint_names)
        self.parents = tuple(joints[j][0] for j in self.joints)
        self.children = tuple(joints[j][1] for j in self.joints)
        self._pairs = [(frames[p], frames[c]) for p, c in zip(self.parents, self.children)]
        self.translations = np.zeros((len(self.joints), 3))
        self.rotations = np.zeros((len(self.joints), 4))

        pin.framesForwardKinematics(self._model, self._data, model.neutral())
        self.static = tuple(
            Transform(name, parent, child, *self._relative(frames[parent], frames[child]))
            for name, (parent, child) in joints.items() if name not in self.joints)

    def _relative(self, parent_id: int, child_id: int) -> tuple[np.ndarray, np.ndarray]:
        rel = self._data.oMf[parent_id].actInv(self._data.oMf[child_id])
        return rel.translation.copy(), pin.Quaternion(rel.rotation).coeffs().copy()

    def moving(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Parent -> child of each controlled joint at q (the model's joint order)."""
        pin.framesForwardKinematics(self._model, self._data, q)
        oMf = self._data.oMf
        for i, (p, c) in enumerate(self._pairs):
            rel = oMf[p].actInv(oMf[c])  # (world_T_parent)^-1 world_T_child
            self.translations[i] = rel.translation
            self.rotations[i] = pin.Quaternion(rel.rotation).coeffs()
        return self.translations, self.rotations
