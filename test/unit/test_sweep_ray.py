"""Sweeps on Ray: the same table as the serial run, resumed without duplicates, complete after
a worker process is killed mid-run. One in-process Ray session (2 CPUs) for the module."""

from __future__ import annotations

import os
import signal
import threading

import pytest
from torque_control_runs import cli, ray_engine, sweep_spec
from torque_control_runs.sweep import PID_DIR_ENV, run_sweep
from torque_control_runs.sweep_run import METRIC_COLUMNS
from torque_control_runs.sweep_table import read

from process_helpers import wait_for

SPEC = dict(laws=["computed_torque", "pd_gravity"], scenarios=["nominal", "payload"],
            durations=[0.3], gains=dict(values={"computed_torque.kp": [100.0, 400.0]}))
DETERMINISTIC = tuple(c for c in METRIC_COLUMNS if c != "compute_time_per_step")


@pytest.fixture(scope="module")
def ray_session():
    ray_engine.start(workers=2)
    yield
    ray_engine.stop()


def _by_id(path) -> dict:
    rows = read(path)
    assert len({r["run_id"] for r in rows}) == len(rows)
    return {r["run_id"]: r for r in rows}


def test_ray_table_equals_the_serial_one_and_a_rerun_skips_it(ray_session, tmp_path):
    configs = sweep_spec.runs(dict(SPEC, seeds=[0, 1]))  # 12: more than the 8 in flight
    serial = run_sweep(configs, str(tmp_path / "serial.csv"), serial=True)
    parallel = run_sweep(configs, str(tmp_path / "ray.csv"))
    assert serial.ran == parallel.ran == len(configs) == 12
    a, b = _by_id(tmp_path / "serial.csv"), _by_id(tmp_path / "ray.csv")
    assert a.keys() == b.keys()
    for run_id in a:  # metric for metric, as written (repr of the same floats)
        assert [a[run_id][c] for c in (*DETERMINISTIC, "status", "error")] == \
               [b[run_id][c] for c in (*DETERMINISTIC, "status", "error")]
    again = run_sweep(configs, str(tmp_path / "ray.csv"))
    assert (again.skipped, again.ran) == (12, 0)
    assert _by_id(tmp_path / "ray.csv") == b


def test_a_killed_worker_is_retried_and_the_table_is_complete(ray_session, tmp_path,
                                                               monkeypatch):
    pids = tmp_path / "pids"
    pids.mkdir()
    monkeypatch.setenv(PID_DIR_ENV, str(pids))
    configs = sweep_spec.runs(dict(SPEC, scenarios=["nominal"]))
    killed = {}

    def kill_first_worker():
        wait_for(lambda: any(pids.iterdir()), 300.0, "a run started")
        victim = sorted(pids.iterdir())[0]
        run_id, pid = victim.name.split(".")
        os.kill(int(pid), signal.SIGKILL)
        killed.update(run_id=run_id, pid=int(pid))
        (pids / "go").touch()  # the runs (and the retry) go on

    killer = threading.Thread(target=kill_first_worker)
    killer.start()
    outcome = run_sweep(configs, str(tmp_path / "sweep.csv"), retries=3)
    killer.join()
    rows = _by_id(tmp_path / "sweep.csv")
    assert set(rows) == {c.run_id for c in configs} and outcome.failed == 0
    assert all(r["status"] == "ok" for r in rows.values())
    attempts = [p for p in pids.iterdir() if p.name.startswith(killed["run_id"] + ".")]
    assert len(attempts) == 2  # the killed attempt and its retry, in another process
    assert str(killed["pid"]) in {p.name.split(".")[1] for p in attempts}


def test_cli_sweep_writes_the_table_resumes_and_exits_1_on_failed_runs(ray_session,
                                                                       tmp_path, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text("laws: [computed_torque]\ndurations: [0.2]\n"
                    "gains: {values: {computed_torque.kp: [400.0, 1.0e9]}}\n")
    out = tmp_path / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out)]) == 1
    rows = read(out / "sweep.csv")
    assert sorted(r["status"] for r in rows) == ["failed", "ok"]
    assert cli.main(["sweep", str(spec), "--out", str(out), "--parquet"]) == 1
    assert "2 already in" in capsys.readouterr().out
    assert len(read(out / "sweep.csv")) == 2
    import pandas

    table = pandas.read_parquet(out / "sweep.parquet")
    assert sorted(table["status"]) == ["failed", "ok"]
    ok = table[table["status"] == "ok"].iloc[0]
    assert float(ok["rms_error"]) == float(next(r for r in rows if r["status"] == "ok")
                                            ["rms_error"])


@pytest.mark.parametrize("argv, words", [
    (["--serial", "--workers", "2"], "--serial runs without Ray"),
    (["--workers", "0"], "expected an integer in [1, 4096]"),
    (["--retries", "-1"], "expected an integer in [0, 100]"),
])
def test_cli_sweep_bad_options_are_refused(tmp_path, capsys, argv, words):
    spec = tmp_path / "spec.yaml"
    spec.write_text("laws: [computed_torque]\ndurations: [0.2]\n")
    with pytest.raises(SystemExit) if "integer" in words else _no_raise():
        code = cli.main(["sweep", str(spec), "--out", str(tmp_path), *argv])
        assert code == 2
    assert words in capsys.readouterr().err


class _no_raise:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
