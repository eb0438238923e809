"""`torque-control` simulates a torque-controlled arm without ROS, replays a recorded run
through its controller and reports on it; with ROS it also brings the nodes up and
benchmarks them.

Each subcommand is a module with `add_arguments(parser)` and `run(args) -> int`, imported
only when used (so the ROS-free subcommands start without rclpy). This module holds the
ROS-free ones; the `torque-control` entry point (`torque_control_ros.cli`) adds `bringup`
and `bench`. The help of each lists one example (`COMMANDS`)."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import textwrap

from torque_control.errors import TorqueControlError

COMMANDS = {  # name: (module, help: whole sentences, example)
    "sim": ("torque_control_runs.commands.sim",
            "Simulates one law on one scenario without ROS and prints the tracking metrics.",
            "torque-control sim --controller passivity_adaptive --scenario payload --duration 10"),
    "scenarios": ("torque_control_runs.commands.scenarios",
                  "Runs every law on every scenario and writes a markdown table and a PNG plot.",
                  "torque-control scenarios --out reports --duration 5"),
    "replay": ("torque_control_runs.commands.replay",
               "Replays a recorded MCAP run through the controller and compares the torques.",
               "torque-control replay RUN.mcap --set kp=50"),
    "report": ("torque_control_runs.commands.report",
               "Writes PNG plots and a markdown summary of a recorded MCAP run.",
               "torque-control report RUN.mcap --out reports/run"),
    "excitation": ("torque_control_runs.commands.excitation",
                   "Writes an excitation trajectory for identification, optimised for the "
                   "condition number of the base regressor.",
                   "torque-control excitation --robot iiwa --duration 30 --out traj.yaml"),
    "identify": ("torque_control_runs.commands.identify",
                 "Identifies payload, link inertias and joint friction from recorded runs and "
                 "writes a params file and a URDF.",
                 "torque-control identify RUN.mcap --holdout RUN2.mcap --out model.yaml"),
    "sweep": ("torque_control_runs.commands.sweep",
              "Runs every combination of a spec's arms, laws, scenarios, seeds and gains on Ray "
              "into one table.",
              "torque-control sweep config/sweeps/quick.yaml --out sweeps"),
    "tune": ("torque_control_runs.commands.tune",
             "Searches a law's gains with Ray Tune and Optuna across a spec's scenarios and "
             "writes the best as a params file.",
             "torque-control tune config/sweeps/tune_computed_torque.yaml --trials 20"),
}


TRACEBACK_ENV = "TORQUE_CONTROL_TRACEBACK"  # set to 1: an unexpected error shows its traceback


class _Parser(argparse.ArgumentParser):
    """A usage error is one line on stderr (not the usage text first) and exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _one_line(exc: BaseException) -> str:
    lines = [x for x in str(exc).splitlines() if x.strip()]
    return lines[0].strip() if lines else type(exc).__name__


def description() -> str:
    """The first paragraph of this module's docstring (whole sentences), wrapped."""
    return textwrap.fill(" ".join(__doc__.split("\n\n")[0].split()), 88)


def main(argv=None, commands: dict | None = None) -> int:
    commands = COMMANDS if commands is None else commands
    parser = _Parser(prog="torque-control", description=description(),
                     formatter_class=argparse.RawDescriptionHelpFormatter,
                     epilog="examples:\n" + "\n".join(f"  {example}" for _, _, example
                                                       in commands.values()))
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    argv = sys.argv[1:] if argv is None else argv
    chosen = next((a for a in argv if not a.startswith("-")), None)
    modules = {}
    for name, (module, help_text, example) in commands.items():
        p = sub.add_parser(name, help=help_text, description=help_text,
                           epilog=f"example:\n  {example}",
                           formatter_class=argparse.RawDescriptionHelpFormatter)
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
