"""One sweep run: the config through `sim`'s own path (`sim_settings.resolve`, `prepare_run`,
the harness), and its row of the table. Any error of the run is the row's `error`.

Metrics beyond `torque_control.metrics` (e_k = q_d(t_k) - q(t_k), K samples every dt):
- settling_time [s]: the time of the last sample with ||e_k|| above twice the largest
  ||e_k|| of the final 20 % (0 when none is), so it is at most 0.8 x the duration;
- overshoot [rad]: max over joints of how far q_i leaves the range [min q_d_i, max q_d_i]
  (0 when q stays inside the desired motion's extremes);
- torque_rms [N m]: sqrt(mean_k ||tau_cmd_k||^2);
- saturated_fraction: the fraction of steps with an applied torque at its limit;
- compute_time_per_step [s]: wall time of the law (and the QP) per step.
"""

from __future__ import annotations

import json
import os
import time
from types import SimpleNamespace

import numpy as np
from torque_control.metrics import FINAL_FRACTION

from .sweep_spec import NO_QP, RunConfig

CONFIG_COLUMNS = ("run_id", "arm", "law", "scenario", "seed", "duration", "torque_qp", "gains")
METRIC_COLUMNS = ("rms_error", "max_error", "final_rms_error", "settling_time", "overshoot",
                  "torque_rms", "max_abs_torque", "saturated_fraction", "limit_violations",
                  "compute_time_per_step", "qp_fallbacks")
COLUMNS = (*CONFIG_COLUMNS, "status", "error", *METRIC_COLUMNS, "wall_time")
SETTLE_FACTOR = 2.0


class _Timed:
    """The law (or QP) with the wall time of its `compute` (`solve`) summed; all else as is."""

    def __init__(self, inner, method: str):
        self._inner, self.seconds = inner, 0.0
        timed = getattr(inner, method)

        def call(*args):
            start = time.perf_counter()
            try:
                return timed(*args)
            finally:
                self.seconds += time.perf_counter() - start
        setattr(self, method, call)

    def __getattr__(self, name):
        return getattr(self._inner, name)


def extra_metrics(result) -> dict:
    """settling_time, overshoot, torque_rms, saturated_fraction of a `SimResult`."""
    e = result.q_d - result.q
    norm = np.sqrt(np.sum(e ** 2, axis=1))
    k = len(norm)
    dt = result.metrics.duration / k
    band = SETTLE_FACTOR * norm[int(np.floor((1.0 - FINAL_FRACTION) * k)):].max()
    outside = np.flatnonzero(norm > band)
    past_top = result.q - result.q_d.max(axis=0)
    past_bottom = result.q_d.min(axis=0) - result.q
    return dict(
        settling_time=float(outside[-1] + 1) * dt if outside.size else 0.0,
        overshoot=float(max(0.0, past_top.max(), past_bottom.max())),
        torque_rms=float(np.sqrt(np.mean(np.sum(result.tau_cmd ** 2, axis=1)))),
        saturated_fraction=result.metrics.saturation_time / result.metrics.duration)


def execute(config: RunConfig, pid_dir: str | None = None) -> dict:
    """The row of one run; never raises for a bad config or a failed run (`error` says why).
    `pid_dir` (tests only): `<run_id>.<pid>` is made there at the start, and the run waits
    for a file `go` there, so that a test can kill the worker of a run that has started."""
    if pid_dir:
        _announce(pid_dir, config.run_id)
    start = time.perf_counter()
    try:
        metrics = _simulate(config)
        status, error = "ok", ""
    except Exception as exc:  # a failed run is a row, not the end of the sweep
        metrics, status, error = {}, "failed", _one_line(exc)
    return row(config, status, error, metrics, time.perf_counter() - start)


def _announce(pid_dir: str, run_id: str) -> None:
    """Leave `<run_id>.<pid>`, then wait for the file `go` (a test kills a worker in between)."""
    open(os.path.join(pid_dir, f"{run_id}.{os.getpid()}"), "w").close()
    while not os.path.exists(os.path.join(pid_dir, "go")):
        time.sleep(0.01)


def row(config: RunConfig, status: str, error: str, metrics: dict, wall: float) -> dict:
    cfg = config.as_dict()
    out = dict(run_id=config.run_id, **{k: cfg[k] for k in CONFIG_COLUMNS[1:-1]},
               gains=json.dumps(cfg["gains"], sort_keys=True), status=status, error=error)
    out.update({k: metrics.get(k, "") for k in METRIC_COLUMNS})
    out["wall_time"] = wall
    return out


def _simulate(config: RunConfig) -> dict:
    from torque_control_sim.experiment import prepare_run
    from torque_control_sim.scenarios import build_scenario

    from . import sim_settings

    scenario = build_scenario(config.scenario, config.arm, config.seed)
    args = SimpleNamespace(params_file=None, controller=config.law, qp_solver=None,
                           torque_qp=None if config.torque_qp == NO_QP else config.torque_qp,
                           set=[f"{name}={json.dumps(value)}" for name, value in config.gains])
    chosen = sim_settings.resolve(args, scenario.nominal, scenario.torque_limits)
    run = prepare_run(chosen.controller, scenario, config.duration, chosen.torque_qp,
                      chosen.qp_solver, friction=chosen.friction, **chosen.gains)
    run.law = law = _Timed(run.law, "compute")
    if run.torque_qp is not None:
        run.torque_qp = qp = _Timed(run.torque_qp, "solve")
    try:
        result = run.simulate()
    finally:
        run.close()
    steps = len(result.t)
    seconds = law.seconds + (qp.seconds if run.torque_qp is not None else 0.0)
    m = result.metrics
    return dict(rms_error=m.rms_error, max_error=m.max_error, final_rms_error=m.final_rms_error,
                max_abs_torque=m.max_abs_torque, limit_violations=m.limit_violations,
                compute_time_per_step=seconds / steps,
                qp_fallbacks=int(qp.fallbacks) if run.torque_qp is not None else 0,
                **extra_metrics(result))


def _one_line(exc: BaseException) -> str:
    lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__
