"""`torque-control`: the command line. Each subcommand is a module of `commands/` with
`add_arguments(parser)` and `run(args) -> int`, imported only when used (so the ROS-free
subcommands start without rclpy)."""

from __future__ import annotations

import argparse
import importlib
import sys

from torque_control.errors import TorqueControlError

COMMANDS = {
    "sim": "Closed-loop simulation without ROS; prints metrics.",
    "scenarios": "Every law on every scenario: markdown table and PNG plot.",
    "bringup": "Start plant, trajectory, controller and recorder nodes from a config file.",
    "replay": "Replay a recorded MCAP run through the controller and compare torques.",
    "report": "PNG plots and a markdown summary of a recorded MCAP run.",
    "bench": "Benchmarks: compute time, loop rate, recorder, replay, memory.",
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="torque-control", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    argv = sys.argv[1:] if argv is None else argv
    chosen = next((a for a in argv if not a.startswith("-")), None)
    modules = {}
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:  # import only the module of the command that runs
            modules[name] = importlib.import_module(f"torque_control_ros.commands.{name}")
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
