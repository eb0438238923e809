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
                "Starts the plant, trajectory, controller and recorder nodes from a params "
                "file and records the run.",
                "torque-control bringup --config config/sim.yaml --duration 10"),
    "bench": ("torque_control_ros.commands.bench",
              "Runs the benchmarks: compute time, loop rate, recorder, replay and memory.",
              "torque-control bench --only compute --steps 1000"),
}


def main(argv=None) -> int:
    return runs_cli.main(argv, COMMANDS)


if __name__ == "__main__":
    sys.exit(main())
