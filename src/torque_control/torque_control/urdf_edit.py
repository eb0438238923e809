"""Edits of a URDF's inertial data on its text, so that pinocchio (the model) and PyBullet
(the plant) load exactly the same perturbed robot."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np

from .errors import ModelError


def parse(urdf_xml: str) -> ET.Element:
    try:
        return ET.fromstring(urdf_xml)
    except ET.ParseError as exc:
        raise ModelError(f"malformed URDF: {exc}") from None


def child_link(root: ET.Element, joint_name: str) -> ET.Element:
    joint = root.find(f"joint[@name='{joint_name}']")
    if joint is None or joint.find("child") is None:
        raise ModelError(f"URDF has no joint named {joint_name!r}")
    name = joint.find("child").get("link")
    link = root.find(f"link[@name='{name}']")
    if link is None:
        raise ModelError(f"URDF joint {joint_name!r} names a missing child link {name!r}")
    return link


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _floats(text: str | None, n: int = 3) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.zeros(n)


def read_inertial(link: ET.Element) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, com, inertia about com) of a link, expressed in the link frame."""
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    origin = inertial.find("origin")
    com = _floats(origin.get("xyz") if origin is not None else None)
    rot = _rpy_matrix(_floats(origin.get("rpy") if origin is not None else None))
    mass = float(inertial.find("mass").get("value"))
    i = inertial.find("inertia")
    g = {k: float(i.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    inertia = np.array([
        [g["ixx"], g["ixy"], g["ixz"]],
        [g["ixy"], g["iyy"], g["iyz"]],
        [g["ixz"], g["iyz"], g["izz"]],
    ])
    return mass, com, rot @ inertia @ rot.T


def write_inertial(link: ET.Element, mass: float, com: np.ndarray, inertia: np.ndarray) -> None:
    old = link.find("inertial")
    if old is not None:
        link.remove(old)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(repr(float(x)) for x in com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(float(mass)))
    ET.SubElement(inertial, "inertia", **{
        "ixx": repr(float(inertia[0, 0])), "ixy": repr(float(inertia[0, 1])),
        "ixz": repr(float(inertia[0, 2])), "iyy": repr(float(inertia[1, 1])),
        "iyz": repr(float(inertia[1, 2])), "izz": repr(float(inertia[2, 2])),
    })


def add_point_mass(link: ET.Element, mass: float, com: np.ndarray) -> None:
    """Rigidly attach a point mass at `com` (link frame) to the link: parallel-axis theorem."""
    m0, c0, i0 = read_inertial(link)
    m = m0 + mass
    c = (m0 * c0 + mass * com) / m

    def shift(mi: float, d: np.ndarray) -> np.ndarray:
        return mi * (d @ d * np.eye(3) - np.outer(d, d))

    write_inertial(link, m, c, i0 + shift(m0, c0 - c) + shift(mass, com - c))


def scale_inertial(link: ET.Element, factor: float) -> None:
    """Scale mass and rotational inertia of a link, centre of mass unchanged."""
    m0, c0, i0 = read_inertial(link)
    if m0 > 0.0:
        write_inertial(link, factor * m0, c0, factor * i0)


def absolute_mesh_paths(root: ET.Element, urdf_dir: str) -> None:
    """Rewrite relative and package:// mesh paths so the URDF can be written anywhere."""
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith("package://"):
            name = name[len("package://"):]
        if not os.path.isabs(name):
            mesh.set("filename", os.path.join(urdf_dir, name))


# [rad] A continuous joint's position limits as a revolute joint (159 000 turns): the same
# dynamics, one angle per joint (pinocchio's continuous joint has nq = 2: cos, sin).
CONTINUOUS_RANGE = 1e6


def continuous_as_revolute(root: ET.Element) -> list[str]:
    """Continuous joints made revolute within -/+ CONTINUOUS_RANGE (angle not wrapped, no limit
    ever near), in place; returns their names."""
    names = []
    for joint in root.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit")
        limit.set("lower", repr(-CONTINUOUS_RANGE))
        limit.set("upper", repr(CONTINUOUS_RANGE))
        names.append(joint.get("name"))
    return names


def expand_xacro(path: str, args: dict) -> str:
    """The URDF text of a xacro file with its <xacro:arg> values from `args`; raises ModelError
    where it does not expand ($(find PKG) needs PKG in the ament index)."""
    import xacro  # only for .xacro files

    try:
        return xacro.process_file(path, mappings={str(k): str(v) for k, v in args.items()}) \
            .toxml()
    except Exception as exc:  # noqa: BLE001 - xacro raises several kinds, each with the reason
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ModelError(f"cannot expand xacro {path}: {reason}") from None


def to_string(root: ET.Element) -> str:
    return ET.tostring(root, encoding="unicode")
