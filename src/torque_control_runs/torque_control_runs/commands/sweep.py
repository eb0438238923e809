"""`torque-control sweep SPEC.yaml`: every run of the spec (arms x laws x scenarios x seeds x
durations x torque QP x gain points) on Ray, a row per run in OUT/sweep.csv; a re-run skips
the runs already there. Progress (done/total, failures, ETA) on stderr; exit 0 when every
run of the table is ok, 1 when some failed (their rows say why)."""

from __future__ import annotations

import os
import sys

from torque_control_runs import ray_engine, sweep_spec
from torque_control_runs.cli_args import input_file, integer, output_dir
from torque_control_runs.sweep import TABLE_NAME, run_sweep

EXIT_FAILED_RUNS = 1
PARQUET_NAME = "sweep.parquet"


def add_engine_arguments(parser) -> None:
    """The engine's options, shared by sweep, tune and replay."""
    parser.add_argument("--address", metavar="HOST:PORT",
                        help="a running Ray cluster (default: $RAY_ADDRESS, else Ray started "
                             "in this process on this machine)")
    parser.add_argument("--workers", type=integer(1, 4096), metavar="N",
                        help="in-process Ray: this many worker CPUs (default: every core)")
    parser.add_argument("--serial", action="store_true",
                        help="no Ray: every run one after the other in this process")


def add_arguments(parser) -> None:
    parser.add_argument("spec", metavar="SPEC.yaml", help="the sweep spec (docs/sweeps.md)")
    parser.add_argument("--out", default=".", metavar="DIR",
                        help=f"directory of {TABLE_NAME} (default: the current one)")
    parser.add_argument("--retries", type=integer(0, 100), default=ray_engine.DEFAULT_RETRIES,
                        metavar="N", help="re-runs of a task whose worker process died "
                                          "(default: %(default)s)")
    parser.add_argument("--parquet", action="store_true",
                        help=f"also write the table as {PARQUET_NAME} (pandas and pyarrow, "
                             "which ray[tune] installs)")
    add_engine_arguments(parser)


def write_parquet(csv_path: str, path: str) -> None:
    """The CSV table as Parquet, written to a temporary name and renamed."""
    import pandas

    partial = path + ".partial"
    pandas.read_csv(csv_path).to_parquet(partial, index=False)
    os.replace(partial, path)


def start_engine(args) -> None:
    if args.serial:
        if args.address or args.workers:
            from torque_control.errors import TorqueControlError

            raise TorqueControlError("--serial runs without Ray: no --address or --workers")
        return
    print(ray_engine.start(args.address, args.workers), file=sys.stderr)


def run(args) -> int:
    input_file(args.spec, "spec")
    configs = sweep_spec.runs(sweep_spec.load(args.spec))
    output_dir(args.out, "--out")
    path = os.path.join(args.out, TABLE_NAME)
    start_engine(args)
    outcome = run_sweep(configs, path, args.serial, args.retries, progress=True)
    if args.parquet:
        write_parquet(path, os.path.join(args.out, PARQUET_NAME))
    rows = outcome.table.rows
    bad = sum(r["status"] != "ok" for r in rows)
    print(f"sweep: {outcome.total} runs: {outcome.skipped} already in {path}, {outcome.ran} "
          f"run now ({outcome.failed} failed); the table holds {len(rows)} rows, {bad} failed")
    return EXIT_FAILED_RUNS if bad else 0
