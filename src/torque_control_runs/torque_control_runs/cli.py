"""`torque-control`: the command line. Each subcommand is a module with
`add_arguments(parser)` and `run(args) -> int`, imported only when used (so the ROS-free
subcommands start without rclpy). This module holds the ROS-free ones; the `torque-control`
entry point (`torque_control_ros.cli`) adds `bringup` and `bench`."""

from __future__ import annotations

import argparse
import importlib
import os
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


TRACEBACK_ENV = "TORQUE_CONTROL_TRACEBACK"  # set to 1: an unexpected error shows its traceback


class _Parser(argparse.ArgumentParser):
    """A usage error is one line on stderr (not the usage text first) and exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _one_line(exc: BaseException) -> str:
    lines = [x for x in str(exc).splitlines() if x.strip()]
    return lines[0].strip() if lines else type(exc).__name__


def main(argv=None, commands: dict | None = None) -> int:
    commands = COMMANDS if commands is None else commands
    parser = _Parser(prog="torque-control", description=__doc__.split("\n")[0])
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
        print(f"torque-control {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except OSError as exc:  # a file the checks could not foresee (disk full, I/O error)
        where = f": {exc.filename}" if exc.filename else ""
        print(f"torque-control {args.command}: error: {exc.strerror or _one_line(exc)}{where}",
              file=sys.stderr)
        return 2
    except Exception as exc:  # the CLI never ends in a traceback
        if os.environ.get(TRACEBACK_ENV) == "1":
            raise
        print(f"torque-control {args.command}: error: unexpected {type(exc).__name__}: "
              f"{_one_line(exc)} ({TRACEBACK_ENV}=1 shows the traceback)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
