"""Arms as their manufacturers describe them: the URDFs of example-robot-data (PyPI, a test
requirement; BSD-3-Clause, each description with its own licence beside it), loaded as
shipped (package:// meshes the plant does not need, links without <inertial>, continuous
joints, grippers)."""

import os
import sysconfig

ROBOTS = os.path.join(sysconfig.get_paths()["purelib"], "cmeel.prefix", "share",
                      "example-robot-data", "robots")
# name -> (URDF under ROBOTS, manufacturer)
ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "Universal Robots"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "Universal Robots"),
    "panda_with_fingers": ("panda_description/urdf/panda.urdf", "Franka Robotics"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "UFACTORY"),
    "so101": ("so_arm_description/urdf/so101.urdf", "The Robot Studio (low-cost, hobby)"),
    "z1": ("z1_description/urdf/z1.urdf", "Unitree"),
    "talos_left_arm": ("talos_data/robots/talos_left_arm.urdf", "PAL Robotics (humanoid arm)"),
    "jaco": ("kinova_description/robots/kinova.urdf", "Kinova (3 continuous joints)"),
}


# The arm's joints where the URDF has more: grippers and fingers are locked (held at 0 in the
# model and the plant, issue 21 item 4), so that the payload hangs on the flange, not on a jaw
# pushed onto its stop (where the adaptive laws froze: 99 % of the steps on the Z1, Talos and
# SO-101).
LOCKED = {"panda_with_fingers": ("panda_finger_joint1", "panda_finger_joint2"),
          "z1": ("jointGripper",), "talos_left_arm": ("gripper_left_joint",),
          "so101": ("gripper",)}


def urdf(name: str) -> str:
    return os.path.join(ROBOTS, ARMS[name][0])


def joints(name: str) -> list[str] | None:
    """The controlled joints of arm `name` (None: every one the URDF moves)."""
    if name not in LOCKED:
        return None
    from torque_control.model import RobotModel

    return [j for j in RobotModel.from_urdf(urdf(name)).joint_names if j not in LOCKED[name]]


def model(name: str):
    """Arm `name` as the claims and tests control it (`joints`)."""
    from torque_control.model import RobotModel

    return RobotModel.from_urdf(urdf(name), joints(name))
