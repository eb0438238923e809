"""`torque-control`: the command line. Each subcommand is a module with
`add_arguments(parser)` and `run(args) -> int`, imported only when used (so the ROS-free
subcommands start without rclpy). This module holds the ROS-free ones; the `torque-control`
entry point (`torque_control_ros.cli`) adds `bringup` and `bench`."""

from __future__ import annotations

import argparse
import importlib
import sys

from torque_control.errors import TorqueControlError

COMMANDS = {  # name: (module, help)
    "sim": ("torque_control_runs.commands.sim",
            "Closed-loop simulation without ROS; prints metrics."),
    "scenarios": ("torque_control_runs.commands.scenarios",
                  "Every law on every scenario: markdown table and PNG plot."),
    "replay": ("torque_control_runs.commands.replay",
               "Replay a recorded MCAP run through the controller and compare torques."),
    "report": ("torque_control_runs.commands.report",
               "PNG plots and a markdown summary of a recorded MCAP run."),
}


def main(argv=None, commands: dict | None = None) -> int:
    commands = COMMANDS if commands is None else commands
    parser = argparse.ArgumentParser(prog="torque-control", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    argv = sys.argv[1:] if argv is None else argv
    chosen = next((a for a in argv if not a.startswith("-")), None)
    modules = {}
    for name, (module, help_text) in commands.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:  # import only the module of the command that runs
            modules[name] = importlib.import_module(module)
            modules[name].add_arguments(p)
    args = parser.parse_args(argv)
    try:
        return int(modules[args.command].run(args) or 0)
    except TorqueControlError as exc:
        print(f"torque-control {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
