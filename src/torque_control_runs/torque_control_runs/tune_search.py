"""Tuning: Ray Tune with Optuna's TPE over a law's named gains, the objective taken across
the spec's cases (arms x scenarios x seeds x durations x torque QP, `sweep_spec`).

    laws: [computed_torque]       # exactly one law
    scenarios: [nominal, payload]
    tune:
      gains: {computed_torque.kp: {low: 50, high: 2000, log: true}}  # inside the bounds
      metric: rms_error           # a sweep metric, minimised
      objective: worst            # worst: max over the cases; weighted: sum w_s x metric
      weights: {nominal: 1.0, payload: 2.0}   # weighted only: per scenario (default 1)
      seed: 0                     # the searcher's

A trial runs every case with its gains (`sweep_run.execute`); a case that fails (gains the
controller refuses, e.g. an unstable sampled loop, or a run that breaks) fails the trial
with that reason (`UnsafeTrial`), which the searcher learns as a failed trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from torque_control.errors import TorqueControlError

from . import sweep_spec
from .sweep_run import METRIC_COLUMNS, execute

TUNE_KEYS = ("gains", "metric", "objective", "weights", "seed")
OBJECTIVES = ("worst", "weighted")
DEFAULT_METRIC = "rms_error"


class UnsafeTrial(Exception):
    """A case of the trial failed; the message is its reason."""


@dataclass(frozen=True)
class TuneSpec:
    law: str
    cases: tuple          # RunConfig without gains, one per case
    ranges: dict          # {gain setting name: (low, high, log)}
    metric: str
    objective: str
    weights: dict         # {scenario: weight}
    seed: int


def parse(spec: dict) -> TuneSpec:
    """The tune section and the cases of a spec; every bad entry refused by name."""
    section = spec.get("tune")
    if not isinstance(section, dict):
        raise TorqueControlError("spec: tune: required, a mapping of " + ", ".join(TUNE_KEYS))
    for key in section:
        if key not in TUNE_KEYS:
            raise TorqueControlError(f"spec: tune: unknown key {key!r}; valid keys: "
                                     f"{', '.join(TUNE_KEYS)}")
    if "gains" in spec:
        raise TorqueControlError("spec: gains: a sweep's; tune searches tune: gains")
    cases = sweep_spec.runs({k: v for k, v in spec.items() if k != "tune"})
    laws = sorted({c.law for c in cases})
    if len(laws) != 1:
        raise TorqueControlError(f"spec: laws: tune takes exactly one law, got {laws}")
    gains = section.get("gains")
    if not isinstance(gains, dict) or not gains:
        raise TorqueControlError("spec: tune: gains: expected a mapping of <law>.<gain> to "
                                 "{low: L, high: H, log: false}")
    ranges = {sweep_spec.gain_name(name, laws): sweep_spec.range_of(name, entry)
              for name, entry in gains.items()}
    metric = section.get("metric", DEFAULT_METRIC)
    usable = [m for m in METRIC_COLUMNS if m != "qp_fallbacks"]
    if metric not in usable:
        raise TorqueControlError(f"spec: tune: metric: unknown {metric!r}; valid: "
                                 f"{', '.join(usable)}")
    objective = section.get("objective", "worst")
    if objective not in OBJECTIVES:
        raise TorqueControlError(f"spec: tune: objective: unknown {objective!r}; valid: "
                                 f"{', '.join(OBJECTIVES)}")
    weights = _weights(section, objective, {c.scenario for c in cases})
    seed = sweep_spec.check_seed(section.get("seed", 0), "tune: seed")
    return TuneSpec(laws[0], tuple(cases), ranges, metric, objective, weights, seed)


def _weights(section: dict, objective: str, scenarios: set) -> dict:
    given = section.get("weights")
    if given is None:
        return {s: 1.0 for s in scenarios}
    if objective != "weighted":
        raise TorqueControlError("spec: tune: weights: only with objective: weighted")
    if not isinstance(given, dict):
        raise TorqueControlError("spec: tune: weights: expected {scenario: weight}")
    for name, w in given.items():
        if name not in scenarios:
            raise TorqueControlError(f"spec: tune: weights: {name!r} is not in scenarios "
                                     f"({', '.join(sorted(scenarios))})")
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0 <= w < np.inf:
            raise TorqueControlError(f"spec: tune: weights: {name}: expected a finite "
                                     f"number >= 0, got {w!r}")
    return {s: float(given.get(s, 1.0)) for s in scenarios}


def aggregate(spec: TuneSpec, rows: list[dict], column: str) -> float:
    """The objective's reduction of one column over the cases' rows."""
    values = np.array([float(r[column]) for r in rows])
    if spec.objective == "worst":
        return float(values.max())
    return float(sum(spec.weights[r["scenario"]] * v for r, v in zip(rows, values)))


def evaluate(spec: TuneSpec, gains: dict) -> dict:
    """Every case with `gains`: {"objective", "torque_rms", "<metric>_<case i>"}; raises
    UnsafeTrial with the first failed case's reason."""
    rows = []
    for case in spec.cases:
        config = sweep_spec.RunConfig(**{**case.as_dict(), "gains": tuple(sorted(gains.items()))})
        row = execute(config)
        if row["status"] != "ok":
            raise UnsafeTrial(f"{case.scenario}, seed {case.seed}: {row['error']}")
        rows.append(row)
    return dict(objective=aggregate(spec, rows, spec.metric),
                torque_rms=aggregate(spec, rows, "torque_rms"),
                **{f"{spec.metric}_{i}": float(r[spec.metric]) for i, r in enumerate(rows)})


def pareto_front(error, torque) -> np.ndarray:
    """Indices of the points no other point beats in both (lower is better), by torque."""
    error, torque = np.asarray(error, float), np.asarray(torque, float)
    order = np.lexsort((error, torque))
    front, best = [], np.inf
    for i in order:
        if error[i] < best:
            front.append(i)
            best = error[i]
    return np.array(front, dtype=int)
