"""Named robots: a name resolves to a URDF path and the joints that are controlled."""

from __future__ import annotations

import os
from dataclasses import dataclass


@dataclass(frozen=True)
class RobotSpec:
    urdf_relpath: str
    joints: tuple[str, ...] | None  # None: every revolute/prismatic joint


ROBOTS: dict[str, RobotSpec] = {
    "iiwa": RobotSpec("kuka_iiwa/model.urdf", None),
    # Panda arm: 7 joints controlled, the two finger joints locked.
    "panda": RobotSpec("franka_panda/panda.urdf", tuple(f"panda_joint{i}" for i in range(1, 8))),
}
DEFAULT_ROBOT = "iiwa"


def pybullet_data_path() -> str:
    import pybullet_data  # data only; importing it loads no simulator

    return pybullet_data.getDataPath()


def resolve_robot(name_or_path: str) -> tuple[str, tuple[str, ...] | None]:
    """Return (urdf_path, default_joints) for a robot name of ROBOTS or a URDF path."""
    spec = ROBOTS.get(name_or_path)
    if spec is not None:
        return os.path.join(pybullet_data_path(), spec.urdf_relpath), spec.joints
    return name_or_path, None
