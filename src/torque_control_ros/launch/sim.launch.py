"""The simulated run with system ROS 2: `ros2 launch torque_control_ros sim.launch.py`.

The same nodes and the same params file as `torque-control bringup` (config/sim.yaml,
installed into the package's share directory): the recorder (record:=false to skip; it
writes runs/<UTC timestamp>.mcap), the controller, the trajectory and the plant. Ctrl-C
stops them all. Arguments: config:=<params file>, record:=true|false.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "torque_control_ros"
NODES = ("controller", "trajectory", "plant")  # the order bringup starts them in


def generate_launch_description():
    config = LaunchConfiguration("config")
    default_config = os.path.join(get_package_share_directory(PACKAGE), "config", "sim.yaml")
    recorder = Node(package=PACKAGE, executable="recorder", name="recorder",
                    parameters=[config], output="screen",
                    condition=IfCondition(LaunchConfiguration("record")))
    nodes = [Node(package=PACKAGE, executable=name, name=name, parameters=[config],
                  output="screen") for name in NODES]
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=default_config,
                              description="ROS 2 params file of the nodes"),
        DeclareLaunchArgument("record", default_value="true",
                              description="start the MCAP recorder"),
        recorder,
        *nodes,
    ])
