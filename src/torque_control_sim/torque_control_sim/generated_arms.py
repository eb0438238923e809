"""Arms generated from parameters (URDF text: solid-cylinder links), to check that nothing in
the core is robot specific (docs/math.md section 15); `write_arm` writes one to a file."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}


@dataclass(frozen=True)
class Joint:
    """A joint and its link: `kind` revolute/prismatic, `axis` x/y/z of the parent's end frame,
    `length` [m] along `direction`, `mass` [kg], `radius` [m], limits [rad or m, rad/s, N m or
    N]."""

    kind: str
    axis: str
    length: float
    mass: float
    lower: float
    upper: float
    velocity: float = 2.0
    effort: float = 200.0
    direction: str = "z"
    radius: float = 0.04


def _inertia(mass, length, radius, direction):
    """Solid cylinder along `direction`, about its centre of mass."""
    axial = 0.5 * mass * radius ** 2
    transverse = mass * (3.0 * radius ** 2 + length ** 2) / 12.0
    return {d: axial if d == direction else transverse for d in "xyz"}


def _vec(v):
    return " ".join(f"{x:.6g}" for x in v)


def arm_urdf(name: str, joints: list[Joint], base_height: float = 0.1) -> str:
    """URDF text: a fixed base link, then one link per joint."""
    parts = ['<?xml version="1.0"?>', f'<robot name="{name}">',
             '  <link name="base"><inertial><origin xyz="0 0 0"/><mass value="5"/>'
             '<inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>'
             '</inertial></link>']
    parent, offset = "base", np.array([0.0, 0.0, base_height])
    for i, j in enumerate(joints, start=1):
        link = f"link{i}"
        along = np.array(AXES[j.direction], dtype=float)
        com = 0.5 * j.length * along
        inertia = _inertia(j.mass, j.length, j.radius, j.direction)
        parts += [
            f'  <joint name="joint{i}" type="{j.kind}">',
            f'    <parent link="{parent}"/><child link="{link}"/>',
            f'    <origin xyz="{_vec(offset)}" rpy="0 0 0"/><axis xyz="{_vec(AXES[j.axis])}"/>',
            f'    <limit lower="{j.lower:.6g}" upper="{j.upper:.6g}" velocity="{j.velocity:.6g}"'
            f' effort="{j.effort:.6g}"/>',
            '  </joint>',
            f'  <link name="{link}"><inertial><origin xyz="{_vec(com)}" rpy="0 0 0"/>'
            f'<mass value="{j.mass:.6g}"/><inertia ixx="{inertia["x"]:.6g}" ixy="0" ixz="0"'
            f' iyy="{inertia["y"]:.6g}" iyz="0" izz="{inertia["z"]:.6g}"/></inertial></link>',
        ]
        parent, offset = link, j.length * along
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


R = np.pi
GENERATED_ARMS: dict[str, list[Joint]] = {
    # Two revolute joints about y: a planar arm in the vertical plane (gravity acts).
    "planar2": [Joint("revolute", "y", 0.5, 3.0, -0.9 * R, 0.9 * R, effort=150.0),
                Joint("revolute", "y", 0.4, 2.0, -0.9 * R, 0.9 * R, effort=80.0)],
    "arm3": [Joint("revolute", "z", 0.3, 4.0, -0.9 * R, 0.9 * R, effort=150.0),
             Joint("revolute", "y", 0.45, 3.0, -0.6 * R, 0.6 * R, effort=150.0),
             Joint("revolute", "y", 0.35, 1.5, -0.75 * R, 0.75 * R, effort=60.0)],
    # Joint 3 prismatic along its link (z), 0.05 ... 0.3 m.
    "arm6": [Joint("revolute", "z", 0.3, 4.0, -0.9 * R, 0.9 * R, effort=200.0),
             Joint("revolute", "y", 0.4, 3.5, -0.6 * R, 0.6 * R, effort=200.0),
             Joint("prismatic", "z", 0.3, 2.0, 0.05, 0.3, velocity=0.5, effort=200.0),
             Joint("revolute", "y", 0.25, 1.5, -0.75 * R, 0.75 * R, effort=60.0),
             Joint("revolute", "z", 0.12, 0.8, -0.9 * R, 0.9 * R, effort=20.0,
                   radius=0.03),
             Joint("revolute", "y", 0.08, 0.4, -0.75 * R, 0.75 * R, effort=10.0,
                   radius=0.03)],
}


def write_arm(directory: str, name: str, joints: list[Joint] | None = None) -> str:
    """Write arm `name` (of GENERATED_ARMS unless `joints` are given) to DIR/name.urdf."""
    path = os.path.join(directory, f"{name}.urdf")
    with open(path, "w", encoding="utf-8") as f:
        f.write(arm_urdf(name, GENERATED_ARMS[name] if joints is None else joints))
    return path
