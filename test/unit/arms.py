"""The generated arms (now in the ROS-free `torque_control_sim.generated_arms`, which the
compute bench uses too), under the name the tests import."""

from torque_control_sim.generated_arms import (AXES, GENERATED_ARMS, R, Joint,  # noqa: F401
                                               arm_urdf, write_arm)
