"""`torque-control report RUN.mcap [--out DIR]`: PNG plots and a markdown summary."""

from __future__ import annotations

import os

from torque_control_runs.cli_args import load_checked, mcap_file, output_dir


def add_arguments(parser) -> None:
    parser.add_argument("run", metavar="RUN.mcap", help="a recorded run (bringup or sim --record)")
    parser.add_argument("--out", metavar="DIR",
                        help="output directory (default: RUN_report next to the file)")


def run(args) -> int:
    from torque_control_runs.report import write_report  # matplotlib only when the command runs

    out = args.out or os.path.splitext(args.run)[0] + "_report"
    mcap_file(args.run)
    output_dir(out, "--out")
    summary = load_checked(args.run, write_report, out)
    print(open(summary, encoding="utf-8").read().split("\n## Plots")[0])
    print(f"report: {summary} (plots in {out})")
    return 0
