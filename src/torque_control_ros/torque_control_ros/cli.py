"""`torque-control`: the command line. The ROS-free subcommands (`sim`, `scenarios`,
`replay`, `report`) live in `torque_control_runs.cli`; this entry point adds the ones that
start ROS processes (`bringup`, `bench`). Only the chosen command's module is imported, so
the ROS-free ones run without rclpy."""

from __future__ import annotations

import sys

from torque_control_runs import cli as runs_cli

COMMANDS = {
    **runs_cli.COMMANDS,
    "bringup": ("torque_control_ros.commands.bringup",
                "Start plant, trajectory, controller and recorder nodes from a config file."),
    "bench": ("torque_control_ros.commands.bench",
              "Benchmarks: compute time, loop rate, recorder, replay, memory."),
}


def main(argv=None) -> int:
    return runs_cli.main(argv, COMMANDS)


if __name__ == "__main__":
    sys.exit(main())
