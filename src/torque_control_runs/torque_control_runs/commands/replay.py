"""`torque-control replay RUN.mcap`: the recorded run through the rebuilt controller.

Without `--controller`/`--set` it is a regression check: every replayed torque must match the
recorded command within `--tolerance`, else exit 1. With them it is a what-if (open loop:
the recorded states through other gains or another law): it reports how the torques differ.
Several files (or folders) are `commands/replay_files`: in parallel, a verdict each.
"""

from __future__ import annotations

import os
import sys
import time

import yaml

from torque_control import settings
from torque_control.errors import TorqueControlError
from torque_control.laws import law_names

from torque_control_runs import offline_replay
from torque_control_runs.cli_args import MAX_TOLERANCE, choice, load_checked, number, reading
from torque_control_runs.params_file import did_you_mean

EXIT_MISMATCH = 1


def add_arguments(parser) -> None:
    parser.add_argument("run", metavar="RUN.mcap", nargs="+",
                        help="a recorded run (bringup or sim --record); several files or "
                             "folders of *.mcap replay in parallel on Ray, a verdict per file")
    parser.add_argument("--junit", metavar="OUT.xml",
                        help="also write the verdicts as a JUnit XML report (for CI)")
    from torque_control_runs.commands.sweep import add_engine_arguments

    add_engine_arguments(parser)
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
        if total >= 5000 or not total:
            of = f"/{total}" if total else ""
            print(f"replay: {done}{of} steps ({time.monotonic() - start:.1f} s)",
                  file=sys.stderr, flush=True)
    return report


MAX_LOSS_LINES = 10


def _describe_losses(recording) -> None:
    """Where the recording is incomplete: counts on stdout, each loss located on stderr."""
    stats = recording.stats
    notes = []
    if stats.reconstructed:
        notes.append(f"{stats.reconstructed} states lost by the recorder, rebuilt from the "
                     "tracking error")
    if stats.inferred:
        notes.append(f"{stats.inferred} references lost, their states found by stamp")
    if stats.trailing:
        notes.append(f"{stats.trailing} trailing unpaired command(s) at the stop (the last "
                     "state answered, its companions not recorded)")
    print(f"replay: {stats.steps} steps" + "".join(f"; {n}" for n in notes))
    for loss in stats.losses[:MAX_LOSS_LINES]:
        print(f"replay: lost: {loss.line()}", file=sys.stderr)
    if len(stats.losses) > MAX_LOSS_LINES:
        print(f"replay: lost: ... and {len(stats.losses) - MAX_LOSS_LINES} more",
              file=sys.stderr)


def _describe_segments(result) -> None:
    if len(result.segments) < 2 and all(s.exact for s in result.segments):
        return
    for seg in result.segments:
        kind = "exact" if seg.exact else "NOT EXACT"
        print(f"replay: segment t = {seg.start_t:.3f} .. {seg.end_t:.3f} s ({seg.steps} steps):"
              f" {kind}, {seg.why}; max deviation {seg.deviation:.3e} N m",
              file=sys.stdout if seg.exact else sys.stderr)


def run(args) -> int:
    if len(args.run) > 1 or args.junit or os.path.isdir(args.run[0]):
        from torque_control_runs.commands.replay_files import run as run_many

        return run_many(args)
    args.run = args.run[0]
    with reading(args.run):  # the file streams through the replay: a damaged chunk is one line
        return _replay(args)


def _replay(args) -> int:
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
    print(f"replay: {args.run}: {recording.parameters['controller_type']}{note}")
    result = offline_replay.replay(recording, overrides, _progress(time.monotonic()),
                                   args.tolerance, keep=False)
    _describe_losses(recording)
    missing, first = recording.gaps()
    if missing:
        print(f"replay: warning: {missing} steps without any recorded state, the first at "
              f"t = {first:.3f} s: replayed segment by segment", file=sys.stderr)
    if what_if:
        changes = ", ".join(f"{k}={v}" for k, v in overrides.items())
        print(f"what-if {changes}: torque difference to the recorded command [N m]")
        print(offline_replay.table(result.joint_names,
                                   {"max abs [N m]": result.deviation, "rms [N m]": result.rms}))
        return 0
    _describe_segments(result)
    print("max |replayed - recorded| torque per joint [N m]")
    print(offline_replay.table(result.joint_names, {"max deviation": result.deviation}))
    ok, line = result.verdict(args.tolerance)
    print(line, file=sys.stdout if ok else sys.stderr)
    return 0 if ok else EXIT_MISMATCH


def _numbers(overrides: dict) -> dict:
    """YAML reads 1e300 and nan as strings; a number is what a user means by them, where the
    setting is a number (`torque_control.settings`)."""
    def number(value):
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                return value
        return [number(x) for x in value] if isinstance(value, list) else value
    kinds = {name: s.kind for name, s in settings.BY_NAME.items()}
    return {k: number(v) if kinds.get(k) in ("float", "floats") else v
            for k, v in overrides.items()}


def _check_names(overrides: dict) -> None:
    """A `--set` name the controller does not take live would be ignored: refuse it, with the
    closest live one."""
    live = [name for name, s in settings.BY_NAME.items() if s.when == "live"]
    for name in overrides:
        if name in settings.BY_NAME and name not in live:
            raise TorqueControlError(f"--set {name}: read at {settings.BY_NAME[name].when}, "
                                     "not a live setting: no what-if of a replay")
        if name not in live:
            raise TorqueControlError(f"--set {name}: unknown parameter{did_you_mean(name, live)}"
                                     "; e.g. blend_time, torque_limits, <law>.<gain>")
