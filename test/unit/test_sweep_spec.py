"""The sweep spec -> runs, each bad entry refused naming it; the run table's resume rules;
the metrics a sweep adds, by their definitions. No Ray here (test_sweep_ray.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose
from torque_control.errors import TorqueControlError
from torque_control.metrics import tracking_metrics
from torque_control_runs import sweep_spec
from torque_control_runs.sweep_run import COLUMNS, execute, extra_metrics
from torque_control_runs.sweep_table import Table, read

BASE = dict(laws=["computed_torque", "pd_gravity"], scenarios=["nominal", "payload"],
            seeds=[0, 1], durations=[0.2])


def test_grid_is_the_product_and_a_law_gets_only_its_own_gains():
    spec = dict(BASE, torque_qp=["none", "default"],
                gains=dict(sampling="grid", values={"computed_torque.kp": [100.0, 400.0],
                                                    "computed_torque.kv": [20.0, 40.0]}))
    runs = sweep_spec.runs(spec)
    # computed_torque: 4 gain points; pd_gravity: its designed gains once
    assert len(runs) == 2 * 2 * 2 * (4 + 1)
    assert all(dict(r.gains) == {} for r in runs if r.law == "pd_gravity")
    assert len({r.run_id for r in runs}) == len(runs)


def test_random_gains_are_reproducible_and_inside_the_range():
    gains = dict(sampling="random", count=5, seed=3,
                 values={"computed_torque.kp": {"low": 50.0, "high": 900.0, "log": True}})
    spec = dict(BASE, laws=["computed_torque"], gains=gains)
    a, b = sweep_spec.runs(spec), sweep_spec.runs(spec)
    assert [r.run_id for r in a] == [r.run_id for r in b]
    kp = np.array([dict(r.gains)["computed_torque.kp"] for r in a[:5]])
    assert np.all((kp >= 50.0) & (kp <= 900.0)) and len(set(kp)) == 5


def test_run_id_is_the_hash_of_the_config():
    run = sweep_spec.runs(dict(BASE, laws=["computed_torque"]))[0]
    same = sweep_spec.RunConfig(**{**run.as_dict(), "gains": ()})
    assert same.run_id == run.run_id and len(run.run_id) == 16
    other = sweep_spec.RunConfig(**{**run.as_dict(), "seed": 7, "gains": ()})
    assert other.run_id != run.run_id


@pytest.mark.parametrize("change, words", [
    ({"lawz": ["pd_gravity"]}, "unknown key 'lawz'"),
    ({"laws": ["computed_torqe"]}, "laws: unknown 'computed_torqe'"),
    ({"laws": []}, "laws: an empty list"),
    ({"scenarios": ["moon"]}, "scenarios: unknown 'moon'"),
    ({"arms": ["no_such_arm.urdf"]}, "neither a robot name"),
    ({"seeds": [-1]}, "seeds: expected an integer"),
    ({"seeds": [1.5]}, "seeds: expected an integer"),
    ({"durations": [0.0]}, "durations: expected a number of seconds"),
    ({"durations": ["2"]}, "durations: expected a number of seconds"),
    ({"torque_qp": ["fast"]}, "torque_qp: unknown 'fast'"),
    ({"gains": [1]}, "gains: expected a mapping"),
    ({"gains": {"values": {"computed_torque.kp": [1.0]}, "step": 2}}, "gains: unknown key"),
    ({"gains": {"sampling": "sobol", "values": {"computed_torque.kp": [1.0]}}},
     "gains: sampling: unknown 'sobol'"),
    ({"gains": {"values": {}}}, "gains: values: expected a mapping"),
    ({"gains": {"values": {"computed_torque.kq": [1.0]}}}, "not a gain setting"),
    ({"gains": {"values": {"passivity.kv": [1.0]}}}, "law passivity is not in laws"),
    ({"gains": {"values": {"computed_torque.kp": 100.0}}}, "sampling grid needs a non-empty"),
    ({"gains": {"values": {"computed_torque.kp": [-5.0]}}}, "computed_torque.kp: must be"),
    ({"gains": {"count": 3, "values": {"computed_torque.kp": [1.0]}}},
     "count: only with sampling: random"),
    ({"gains": {"sampling": "random", "values": {"computed_torque.kp": [1.0]}}},
     "count: expected an integer"),
    ({"gains": {"sampling": "random", "count": 2,
                "values": {"computed_torque.kp": {"low": 5.0}}}}, "expected {low: L"),
    ({"gains": {"sampling": "random", "count": 2,
                "values": {"computed_torque.kp": {"low": 9.0, "high": 5.0}}}}, "low < high"),
    ({"gains": {"sampling": "random", "count": 2,
                "values": {"computed_torque.kp": {"low": -9.0, "high": 5.0}}}},
     "the controller's bounds"),
    ({"laws": ["robust_inverse_dynamics"],
      "gains": {"sampling": "random", "count": 2,
                "values": {"robust_inverse_dynamics.rho": {"low": 0.0, "high": 5.0,
                                                           "log": True}}}},
     "log: true needs low > 0"),
])
def test_bad_spec_entries_are_refused_by_name(change, words):
    with pytest.raises(TorqueControlError) as info:
        sweep_spec.runs({**BASE, **change})
    assert words in str(info.value) and "\n" not in str(info.value)


def test_spec_file_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("laws: [a\n")
    with pytest.raises(TorqueControlError, match="not YAML"):
        sweep_spec.load(str(bad))
    bad.write_text("- a\n")
    with pytest.raises(TorqueControlError, match="expected a mapping"):
        sweep_spec.load(str(bad))
    with pytest.raises(TorqueControlError, match="No such file"):
        sweep_spec.load(str(tmp_path / "missing.yaml"))


def _row(run_id: str, value: float) -> dict:
    return {c: "" for c in COLUMNS} | {"run_id": run_id, "status": "ok", "rms_error": value}


def test_table_cuts_a_half_written_row_and_never_duplicates(tmp_path):
    path = str(tmp_path / "sweep.csv")
    table = Table(path, COLUMNS)
    table.append(_row("a" * 16, 0.1))
    table.append(_row("a" * 16, 0.2))  # a retried task's second answer: not a second row
    with open(path, "a") as f:
        f.write("b" * 16 + ",iiwa,computed_")  # a crash in the middle of a line
    again = Table(path, COLUMNS)
    assert again.done == {"a" * 16}
    again.append(_row("c" * 16, 1 / 3))
    rows = read(path)
    assert [r["run_id"] for r in rows] == ["a" * 16, "c" * 16]
    assert float(rows[1]["rms_error"]) == 1 / 3  # repr: exact round trip


def test_table_of_other_columns_is_refused(tmp_path):
    path = tmp_path / "sweep.csv"
    path.write_text("x,y\n1,2\n")
    with pytest.raises(TorqueControlError, match="other columns"):
        Table(str(path), COLUMNS)


def test_extra_metrics_by_their_definitions():
    rng = np.random.default_rng(0)
    k, n, dt = 1000, 3, 1e-3
    t = np.arange(k) * dt
    q_d = np.sin(2 * np.pi * t)[:, None] * np.ones(n)
    decay = np.exp(-t / 0.05)[:, None]
    q = q_d - 0.1 * decay * np.array([1.0, -1.0, 0.5])  # error decays; joint 1 overshoots
    tau = rng.normal(size=(k, n))
    limits = np.full(n, 1.5)
    applied = np.clip(tau, -limits, limits)

    class Result:
        pass
    r = Result()
    r.q, r.q_d, r.tau_cmd = q, q_d, tau
    r.metrics = tracking_metrics(dt, q, q_d, tau, applied, -limits, limits)
    m = extra_metrics(r)
    norm = np.linalg.norm(q_d - q, axis=1)
    band = 2 * norm[800:].max()
    settled = int(round(m["settling_time"] / dt))
    assert np.all(norm[settled:] <= band) and norm[settled - 1] > band
    assert m["settling_time"] <= 0.8 * k * dt
    assert_allclose(m["overshoot"], max(0.0, (q - q_d.max(axis=0)).max(),
                                        (q_d.min(axis=0) - q).max()))
    assert m["overshoot"] > 0
    assert_allclose(m["torque_rms"], np.sqrt(np.mean(np.sum(tau ** 2, axis=1))))
    assert_allclose(m["saturated_fraction"], np.mean(np.any(np.abs(tau) >= 1.5, axis=1)))


def test_a_run_gives_sims_numbers_and_a_failing_run_is_a_row():
    from torque_control_sim.experiment import prepare_run
    from torque_control_sim.scenarios import build_scenario

    good, bad = sweep_spec.runs(dict(laws=["computed_torque"], durations=[0.2], gains=dict(
        values={"computed_torque.kp": [400.0, 1e9]})))
    row = execute(good)
    assert row["status"] == "ok" and row["error"] == ""
    run = prepare_run("computed_torque", build_scenario("nominal", "iiwa", 0), 0.2, kp=400.0)
    try:
        expected = run.simulate().metrics
    finally:
        run.close()
    assert_allclose(row["rms_error"], expected.rms_error, rtol=0, atol=0)
    assert_allclose(row["max_abs_torque"], expected.max_abs_torque, rtol=0, atol=0)
    assert row["compute_time_per_step"] > 0
    failed = execute(bad)
    assert failed["status"] == "failed" and failed["rms_error"] == ""
    assert "computed_torque.kp" in failed["error"] and "\n" not in failed["error"]
    assert json.loads(failed["gains"]) == {"computed_torque.kp": 1e9}


def test_every_example_spec_parses():
    import glob
    import os

    from torque_control_runs import tune_search

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    paths = sorted(glob.glob(os.path.join(root, "config", "sweeps", "*.yaml")))
    assert len(paths) >= 3
    counts = {}
    for path in paths:
        spec = sweep_spec.load(path)
        if "tune" in spec:
            counts[os.path.basename(path)] = len(tune_search.parse(spec).cases)
        else:
            counts[os.path.basename(path)] = len(sweep_spec.runs(spec))
    # the counts their comments state
    assert counts["quick.yaml"] == 20 and counts["random_gains.yaml"] == 48
    assert counts["tune_computed_torque.yaml"] == 2
