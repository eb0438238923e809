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


def urdf(name: str) -> str:
    return os.path.join(ROBOTS, ARMS[name][0])
