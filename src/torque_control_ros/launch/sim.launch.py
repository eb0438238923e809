"""The simulated run with system ROS 2: `ros2 launch torque_control_ros sim.launch.py`.

The same nodes and the same params file as `torque-control bringup` (config/sim.yaml,
installed into the package's share directory): the recorder (record:=false to skip; it
writes runs/<UTC timestamp>.mcap), the controller, the trajectory and the plant, all at
once as bringup starts them: with the recorder, the three wait for it
(`wait_for_recorder`), so the recording holds the run from its first step whatever the start
order. Ctrl-C stops them all (the recorder drains what is in flight). Arguments:
config:=<params file>, record:=true|false.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "torque_control_ros"
NODES = ("controller", "trajectory", "plant")
HANDSHAKE = NODES  # they wait for the recorder when it is started


def generate_launch_description():
    config = LaunchConfiguration("config")
    record = LaunchConfiguration("record")
    default_config = os.path.join(get_package_share_directory(PACKAGE), "config", "sim.yaml")
    recorder = Node(package=PACKAGE, executable="recorder", name="recorder",
                    parameters=[config], output="screen",
                    condition=IfCondition(record))
    nodes = [Node(package=PACKAGE, executable=name, name=name, output="screen",
                  parameters=[config] + ([{"wait_for_recorder": record}]
                                         if name in HANDSHAKE else []))
             for name in NODES]
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=default_config,
                              description="ROS 2 params file of the nodes"),
        DeclareLaunchArgument("record", default_value="true",
                              description="start the MCAP recorder"),
        recorder,
        *nodes,
    ])
