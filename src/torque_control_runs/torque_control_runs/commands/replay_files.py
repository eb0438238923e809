"""`torque-control replay RUN1.mcap RUN2.mcap DIR ...`: every file's regression replay on Ray
(`replay_many`), a verdict line per file as it ends, `--junit OUT.xml`; exit 0 only if every
file replays within the tolerance, 1 otherwise (a mismatch, a file that does not replay)."""

from __future__ import annotations

from torque_control.errors import TorqueControlError

from torque_control_runs import ray_engine, replay_many
from torque_control_runs.cli_args import output_file
from torque_control_runs.commands.sweep import start_engine

EXIT_NOT_ALL = 1


def run(args) -> int:
    if args.controller or args.set:
        raise TorqueControlError("--controller/--set: a what-if replays one file, not "
                                 f"{len(args.run)}")
    if args.junit:
        output_file(args.junit, "--junit")
    files = replay_many.recordings(args.run)
    start_engine(args)
    progress = ray_engine.Progress("replay", len(files))
    verdicts = []
    for (path, _), verdict, lost in ray_engine.map_unordered(
            replay_many.replay_file, [(f, args.tolerance) for f in files], serial=args.serial):
        if verdict is None:
            verdict = replay_many.FileVerdict(path, replay_many.ERROR,
                                              f"replay: not replayed: {lost}")
        verdicts.append(verdict)
        print(f"{verdict.path}: {verdict.status}: {verdict.line}", flush=True)
        progress.update(verdict.status != replay_many.OK)
    verdicts.sort(key=lambda v: files.index(v.path))
    if args.junit:
        replay_many.junit(verdicts, args.junit)
    bad = [v for v in verdicts if v.status != replay_many.OK]
    print(f"replay: {len(files) - len(bad)} of {len(files)} files replay"
          + (f"; not: {', '.join(v.path for v in bad)}" if bad else ""))
    return EXIT_NOT_ALL if bad else 0
