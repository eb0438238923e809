"""A sweep: the spec's runs (`sweep_spec`) on the engine (`ray_engine`) into one table
(`sweep_table`), skipping the runs the table already holds.

`PID_DIR_ENV` (tests only; unset in normal use): where each run's worker leaves
`<run_id>.<pid>` at its start, then waits for a file `go` there (how a test kills the worker
of a run that has started).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from . import ray_engine
from .sweep_run import COLUMNS, execute, row
from .sweep_table import Table

PID_DIR_ENV = "TORQUE_CONTROL_SWEEP_PID_DIR"
TABLE_NAME = "sweep.csv"


@dataclass
class Outcome:
    table: Table
    total: int      # runs in the spec
    skipped: int    # already in the table
    ran: int
    failed: int     # of those run now


def _task(item) -> dict:
    config, pid_dir = item
    return execute(config, pid_dir)


def run_sweep(configs: list, table_path: str, serial: bool = False,
              retries: int = ray_engine.DEFAULT_RETRIES, progress: bool = False) -> Outcome:
    """Every config not yet in the table, each row appended as its run ends. The engine is
    started by the caller (`ray_engine.start`) unless `serial`."""
    table = Table(table_path, COLUMNS)
    todo = [c for c in configs if c.run_id not in table.done]
    pid_dir = os.environ.get(PID_DIR_ENV) or None
    failed = 0
    bar = ray_engine.Progress("sweep", len(todo)) if progress and todo else None
    for (config, _), value, lost in ray_engine.map_unordered(
            _task, [(c, pid_dir) for c in todo], retries, serial):
        if value is None:
            value = row(config, "failed", lost, {}, 0.0)
        table.append(value)
        failed += value["status"] != "ok"
        if bar is not None:
            bar.update(value["status"] != "ok")
    return Outcome(table, len(configs), len(configs) - len(todo), len(todo), failed)
