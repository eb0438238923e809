"""`torque-control replay RUN.mcap`: the recorded run through the rebuilt controller.

Without `--controller`/`--set` it is a regression check: every replayed torque must match the
recorded command within `--tolerance`, else exit 1. With them it is a what-if (open loop:
the recorded states through other gains or another law): it reports how the torques differ.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import yaml

from torque_control.controller import DEFAULTS
from torque_control.errors import TorqueControlError
from torque_control.laws import gains_class, law_names

from torque_control_runs import offline_replay
from torque_control_runs.cli_args import MAX_TOLERANCE, choice, load_checked, number
from torque_control_runs.params_file import did_you_mean

EXIT_MISMATCH = 1


def add_arguments(parser) -> None:
    parser.add_argument("run", metavar="RUN.mcap", help="a recorded run (bringup or sim --record)")
    parser.add_argument("--tolerance", type=number(0.0, MAX_TOLERANCE, unit="N m"),
                        default=offline_replay.DEFAULT_TOLERANCE,
                        help="max |replayed - recorded| torque [N m] (default %(default)g)")
    parser.add_argument("--controller", metavar="NAME", type=choice("controller", law_names()),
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


def run(args) -> int:
    recording = load_checked(args.run, offline_replay.load)
    law = args.controller or recording.parameters["controller_type"]
    try:
        overrides = _numbers(offline_replay.parse_overrides(args.set, law))
    except yaml.YAMLError as exc:
        raise TorqueControlError(f"--set: a value is not YAML: {str(exc).splitlines()[0]}") \
            from None
    _check_names(overrides)
    if args.controller:
        overrides["controller_type"] = args.controller
    what_if = bool(overrides)
    note = " (file truncated: replaying what was written)" if recording.truncated else ""
    if recording.reconstructed:
        note += (f" ({recording.reconstructed} states lost by the recorder, rebuilt from the "
                 "tracking error)")
    print(f"replay: {args.run}: {len(recording.steps)} steps of "
          f"{recording.parameters['controller_type']}{note}")
    missing, first = recording.gaps()
    if missing:
        print(f"replay: warning: {missing} steps missing from the recording (the recorder lost "
              f"them), the first after t = {first:.3f} s: a stateful law's replay departs "
              "from the recording there", file=sys.stderr)
    result = offline_replay.replay(recording, overrides, _progress(time.monotonic()),
                                   args.tolerance)
    diff = result.tau - result.tau_recorded
    if what_if:
        changes = ", ".join(f"{k}={v}" for k, v in overrides.items())
        print(f"what-if {changes}: torque difference to the recorded command [N m]")
        rms = np.sqrt(np.mean(diff ** 2, axis=0)) if len(diff) else result.deviation
        print(offline_replay.table(result.joint_names,
                                   {"max abs [N m]": result.deviation, "rms [N m]": rms}))
        return 0
    print("max |replayed - recorded| torque per joint [N m]")
    print(offline_replay.table(result.joint_names, {"max deviation": result.deviation}))
    ok, line = offline_replay.verdict(result.joint_names, result.t, result.tau,
                                      result.tau_recorded, args.tolerance)
    print(line, file=sys.stdout if ok else sys.stderr)
    return 0 if ok else EXIT_MISMATCH


def _numbers(overrides: dict) -> dict:
    """YAML reads 1e300 and nan as strings; a number is what a user means by them."""
    def number(value):
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                return value
        return [number(x) for x in value] if isinstance(value, list) else value
    return {k: v if k == "controller_type" or k.startswith("torque_qp.") else number(v)
            for k, v in overrides.items()}


def _check_names(overrides: dict) -> None:
    """A `--set` name the controller does not know would be ignored: refuse it, with the
    closest known one."""
    known = {*DEFAULTS, "torque_limits", "state_guard.position_margin",
             *(f"{law}.{spec.name}" for law in law_names()
               for spec in gains_class(law).field_specs())}
    for name in overrides:
        if name not in known:
            raise TorqueControlError(f"--set {name}: unknown parameter{did_you_mean(name, known)}"
                                     "; e.g. blend_time, torque_limits, <law>.<gain>")
