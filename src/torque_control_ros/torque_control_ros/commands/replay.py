"""`torque-control replay RUN.mcap`: the recorded run through the rebuilt controller.

Without `--controller`/`--set` it is a regression check: every replayed torque must match the
recorded command within `--tolerance`, else exit 1. With them it is a what-if (open loop:
the recorded states through other gains or another law): it reports how the torques differ.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from .. import offline_replay

EXIT_MISMATCH = 1


def add_arguments(parser) -> None:
    parser.add_argument("run", metavar="RUN.mcap", help="a recorded run (bringup or sim --record)")
    parser.add_argument("--tolerance", type=float, default=offline_replay.DEFAULT_TOLERANCE,
                        help="max |replayed - recorded| torque [N m] (default %(default)g)")
    parser.add_argument("--controller", metavar="NAME",
                        help="what-if: replay through this law instead of the recorded one")
    parser.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                        help="what-if: a parameter (e.g. computed_torque.kp=100, or kp=100 for "
                             "the replayed law); YAML values, e.g. kp=[100,100,80,80,50,50,50]")


def _progress(start: float):
    def report(done: int, total: int) -> None:
        if total >= 5000:
            print(f"replay: {done}/{total} steps ({time.monotonic() - start:.1f} s)",
                  file=sys.stderr, flush=True)
    return report


def _table(names, rows: dict) -> str:
    header = "| joint | " + " | ".join(rows) + " |"
    lines = [header, "|" + "---|" * (len(rows) + 1)]
    for i, name in enumerate(names):
        lines.append(f"| {name} | " + " | ".join(f"{v[i]:.3e}" for v in rows.values()) + " |")
    return "\n".join(lines)


def run(args) -> int:
    recording = offline_replay.load(args.run)
    law = args.controller or recording.parameters["controller_type"]
    overrides = offline_replay.parse_overrides(args.set, law)
    if args.controller:
        overrides["controller_type"] = args.controller
    what_if = bool(overrides)
    note = " (file truncated: replaying what was written)" if recording.truncated else ""
    print(f"replay: {args.run}: {len(recording.steps)} steps of "
          f"{recording.parameters['controller_type']}{note}")
    result = offline_replay.replay(recording, overrides, _progress(time.monotonic()))
    diff = result.tau - result.tau_recorded
    if what_if:
        changes = ", ".join(f"{k}={v}" for k, v in overrides.items())
        print(f"what-if {changes}: torque difference to the recorded command [N m]")
        rms = np.sqrt(np.mean(diff ** 2, axis=0)) if len(diff) else result.deviation
        print(_table(result.joint_names, {"max abs [N m]": result.deviation, "rms [N m]": rms}))
        return 0
    print("max |replayed - recorded| torque per joint [N m]")
    print(_table(result.joint_names, {"max deviation": result.deviation}))
    worst = float(np.max(result.deviation, initial=0.0))
    if worst > args.tolerance:
        over = np.any(np.abs(diff) > args.tolerance, axis=1)
        k, j = np.unravel_index(np.argmax(np.abs(diff)), diff.shape)
        print(f"replay: MISMATCH: {result.joint_names[j]} deviates by {worst:.3e} N m > "
              f"tolerance {args.tolerance:g} N m; {int(np.count_nonzero(over))} of {len(over)} "
              f"steps off, the first at t = {result.t[np.argmax(over)]:.3f} s; worst at "
              f"t = {result.t[k]:.3f} s: replayed {result.tau[k, j]:.9g}, recorded "
              f"{result.tau_recorded[k, j]:.9g}", file=sys.stderr)
        return EXIT_MISMATCH
    print(f"replay: OK: max deviation {worst:.3e} N m <= tolerance {args.tolerance:g} N m")
    return 0
