"""`torque-control tune`: the tune section's checks, the objective's reductions, the Pareto
front by its definition, and a seeded Ray Tune + Optuna run whose unsafe suggestions are
failed trials with the reason and whose best gains the controller's settings load as is."""

from __future__ import annotations

import csv
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from torque_control.errors import TorqueControlError
from torque_control_runs import cli, ray_engine, sim_settings, tune_search
from torque_control_sim.scenarios import build_scenario

BASE = dict(laws=["pd_gravity"], scenarios=["nominal", "payload"], durations=[0.2])
RANGE = {"pd_gravity.kp": {"low": 1.0, "high": 2000.0, "log": True}}


@pytest.mark.parametrize("change, words", [
    ({}, "spec: tune: required"),
    ({"tune": {"gains": RANGE, "budget": 3}}, "tune: unknown key 'budget'"),
    ({"tune": {"gains": RANGE}, "laws": ["pd_gravity", "passivity"]}, "exactly one law"),
    ({"tune": {"gains": RANGE}, "gains": {"values": {"pd_gravity.kp": [1.0]}}},
     "gains: a sweep's"),
    ({"tune": {"gains": {}}}, "tune: gains: expected a mapping"),
    ({"tune": {"gains": {"pd_gravity.kp": [1.0, 2.0]}}}, "expected {low: L"),
    ({"tune": {"gains": {"pd_gravity.kp": {"low": -1.0, "high": 2.0}}}},
     "the controller's bounds"),
    ({"tune": {"gains": {"passivity.kv": {"low": 1.0, "high": 2.0}}}}, "not in laws"),
    ({"tune": {"gains": RANGE, "metric": "beauty"}}, "metric: unknown 'beauty'"),
    ({"tune": {"gains": RANGE, "objective": "best"}}, "objective: unknown 'best'"),
    ({"tune": {"gains": RANGE, "weights": {"nominal": 2.0}}}, "only with objective: weighted"),
    ({"tune": {"gains": RANGE, "objective": "weighted", "weights": {"moon": 2.0}}},
     "'moon' is not in scenarios"),
    ({"tune": {"gains": RANGE, "objective": "weighted", "weights": {"nominal": -2.0}}},
     "expected a finite number >= 0"),
    ({"tune": {"gains": RANGE, "seed": -3}}, "tune: seed: expected an integer"),
])
def test_bad_tune_entries_are_refused_by_name(change, words):
    with pytest.raises(TorqueControlError) as info:
        tune_search.parse({**BASE, **change})
    assert words in str(info.value) and "\n" not in str(info.value)


def test_worst_is_the_max_and_weighted_the_weighted_sum():
    rows = [dict(scenario="nominal", rms_error=0.1), dict(scenario="payload", rms_error=0.4)]
    worst = tune_search.parse({**BASE, "tune": {"gains": RANGE}})
    assert tune_search.aggregate(worst, rows, "rms_error") == 0.4
    weighted = tune_search.parse({**BASE, "tune": {"gains": RANGE, "objective": "weighted",
                                                   "weights": {"payload": 3.0}}})
    assert_allclose(tune_search.aggregate(weighted, rows, "rms_error"), 0.1 + 3.0 * 0.4)


def test_pareto_front_is_the_set_of_undominated_points():
    rng = np.random.default_rng(4)
    error, torque = rng.random(60), rng.random(60)
    front = set(tune_search.pareto_front(error, torque).tolist())
    for i in range(60):
        dominated = np.any((error <= error[i]) & (torque <= torque[i])
                           & ((error < error[i]) | (torque < torque[i])))
        assert (i in front) == (not dominated)


@pytest.fixture(scope="module")
def ray_session():
    ray_engine.start(workers=2)
    yield
    ray_engine.stop()


def test_tune_fails_unsafe_trials_with_the_reason_and_promotes_loadable_gains(
        ray_session, tmp_path, capsys):
    # pd_gravity's kp above ~100 makes joint 7's sampled loop unstable (GainLimits): the
    # seeded search over [1, 2000] suggests both kinds
    spec_path = tmp_path / "tune.yaml"
    spec_path.write_text("laws: [pd_gravity]\nscenarios: [nominal, payload]\n"
                         "durations: [0.2]\ntune:\n  gains: {pd_gravity.kp: {low: 1.0, "
                         "high: 2000.0, log: true}}\n  seed: 0\n")
    out = tmp_path / "out"
    assert cli.main(["tune", str(spec_path), "--trials", "6", "--out", str(out)]) == 0
    with open(out / "tune_trials.csv", newline="") as f:
        trials = list(csv.DictReader(f))
    assert len(trials) == 6
    failed = [t for t in trials if t["status"] == "failed"]
    ok = [t for t in trials if t["status"] == "ok"]
    assert failed and ok
    assert all("would make the loop" in t["error"] and float(t["pd_gravity.kp"]) > 50
               for t in failed)
    best = min(ok, key=lambda t: float(t["objective"]))
    # the promoted file through the controller's own settings check (as sim --params-file)
    scenario = build_scenario("nominal", "iiwa", 0)
    args = SimpleNamespace(params_file=str(out / "best_gains.yaml"), set=[], controller=None,
                           torque_qp=None, qp_solver=None)
    chosen = sim_settings.resolve(args, scenario.nominal, scenario.torque_limits)
    assert chosen.controller == "pd_gravity" and chosen.torque_qp is None
    assert_allclose(chosen.gains["kp"], float(best["pd_gravity.kp"]), rtol=0, atol=0)
    # the objective is what the cases give again with those gains (worst of the two)
    spec = tune_search.parse({**BASE, "tune": {"gains": RANGE}})
    again = tune_search.evaluate(spec, {"pd_gravity.kp": float(best["pd_gravity.kp"])})
    assert_allclose(again["objective"], float(best["objective"]), rtol=0, atol=0)
    assert again["objective"] == max(again["rms_error_0"], again["rms_error_1"])
    assert (out / "tune_pareto.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv, words", [
    (["--serial"], "--serial: tune runs on Ray Tune"),
    (["--trials", "0"], "expected an integer in [1, 100000]"),
])
def test_bad_tune_options_are_refused(tmp_path, capsys, argv, words):
    spec_path = tmp_path / "tune.yaml"
    spec_path.write_text("laws: [pd_gravity]\ntune: {gains: {pd_gravity.kp: {low: 1.0, "
                         "high: 2.0}}}\n")
    try:
        code = cli.main(["tune", str(spec_path), "--out", str(tmp_path), *argv])
    except SystemExit as exc:  # argparse's own refusal
        code = exc.code
    assert code == 2 and words in capsys.readouterr().err
