"""A sweep stopped by Ctrl-C (SIGINT to the command's process) resumes where it stopped: the
second run runs only the missing runs, and the table holds each run once."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

from torque_control_runs.sweep_table import read

from process_helpers import wait_for

SPEC = ("laws: [computed_torque]\nscenarios: [nominal, payload]\ndurations: [0.3]\n"
        "gains: {values: {computed_torque.kp: [100.0, 200.0, 300.0, 400.0, 500.0, 600.0]}}\n")


def _rows(path) -> int:
    try:
        with open(path) as f:
            return max(0, sum(1 for _ in f) - 1)
    except FileNotFoundError:
        return 0


def test_a_sweep_stopped_by_ctrl_c_resumes_without_duplicates(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    table = tmp_path / "sweep.csv"
    argv = [sys.executable, "-m", "torque_control_runs.cli", "sweep", str(spec), "--out",
            str(tmp_path), "--serial"]
    first = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: _rows(table) >= 2 or first.poll() is not None, 300.0, "two rows written")
    first.send_signal(signal.SIGINT)
    first.communicate()
    stopped_with = len(read(table))
    assert 2 <= stopped_with <= 12
    second = subprocess.run(argv, capture_output=True, text=True, env=dict(os.environ))
    assert second.returncode == 0, second.stderr
    assert f"{stopped_with} already in" in second.stdout
    rows = read(table)
    assert len(rows) == 12 and len({r["run_id"] for r in rows}) == 12
    assert all(r["status"] == "ok" for r in rows)
