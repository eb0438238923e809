"""`torque-control bench`: every benchmark of docs/benchmarks.md, in one run on this machine."""

from __future__ import annotations

import json
import os

from torque_control_runs.cli_args import integer, number

SECTIONS = ("compute", "closed_loop", "realtime", "recorder", "replay", "sweeps")


def add_arguments(parser) -> None:
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    parser.add_argument("--markdown", metavar="FILE", default="docs/benchmarks.md",
                        help="markdown report (default: %(default)s)")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS),
                        help="run only these sections")
    parser.add_argument("--steps", type=integer(1, 10_000_000), default=10_000,
                        help="control steps timed per law and QP variant (default: %(default)s)")
    parser.add_argument("--realtime-seconds", type=number(0.0, 3600.0, False, "s"),
                        default=60.0,
                        help="length of the real-time run (default: %(default)s)")
    parser.add_argument("--recorder-seconds", type=number(0.0, 3600.0, False, "s"),
                        default=60.0, help="length of the recorder run (default: %(default)s)")
    parser.add_argument("--long-seconds", type=number(0.0, 24 * 3600.0, True, "s"),
                        default=3600.0, help="length of the recording whose replay and report "
                        "peak memory is measured; 0: not measured (default: %(default)s)")


def run(args) -> int:
    from torque_control_runs.bench import markdown

    results = {"machine": markdown.machine()}
    if "compute" in args.only:
        from torque_control_runs.bench import compute

        print("bench: control-step compute time", flush=True)
        results["compute"] = compute.run(args.steps)
    ros_sections = [s for s in args.only if s not in ("compute", "sweeps")]
    if ros_sections:
        from torque_control_ros.bench import ros_loops

        results.update(ros_loops.run(ros_sections, args))
    if "sweeps" in args.only:  # ROS-free: sweeps on Ray (docs/sweeps.md)
        from torque_control_runs.bench import sweep_bench

        print("bench: sweeps on Ray", flush=True)
        results["sweeps"] = sweep_bench.section(sweep_bench.measure())
    os.makedirs(os.path.dirname(os.path.abspath(args.markdown)), exist_ok=True)
    with open(args.markdown, "w", encoding="utf-8") as f:
        f.write(markdown.render(results))
    print(f"bench: wrote {args.markdown}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(results, f, indent=2)
        print(f"bench: wrote {args.json}")
    return 0
