from glob import glob

from setuptools import find_packages, setup

package_name = "torque_control_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "torque-control = torque_control_ros.cli:main",
            "plant = torque_control_ros.plant_node:main",
            "trajectory = torque_control_ros.trajectory_node:main",
            "controller = torque_control_ros.controller_node:main",
            "recorder = torque_control_ros.recorder_node:main",
            "replay = torque_control_ros.replay_node:main",
        ],
    },
)
