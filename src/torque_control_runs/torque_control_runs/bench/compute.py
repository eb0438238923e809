"""Control-step compute time per law and torque-QP variant, beside one pinocchio RNEA call.

The states are those of a real closed-loop run (the `saturation` scenario, so the QP has
active limits) on the iiwa and on the generated 6-joint arm (`generated_arms.arm6`, with a
prismatic joint); each law is timed over the same recorded states with a fresh instance,
and told after each step the torque that was applied there (`observe_applied`, as the
controller tells it its own): the adaptive laws' prediction error is then taken against
the torque that made the next state, not against their own command, which another law's
states never followed.
Targets, relative to one RNEA call measured on the same states in the same run: p99 <= 50x
the RNEA p99 without the QP, <= 100x with it.

Each sequence is timed PASSES times (a fresh law each time: the same computation step by
step) and each step's time is the minimum over the passes: a step's own cost is the same in
every pass, while the host's interruptions (this 2-core VM: the same law's pass p99 moved
81-404 us between passes a minute apart) rarely hit the same step in every pass. The p50 and p99
are of those per-step minima, for the RNEA call and the laws alike; `raw_p99_us` is the
median of the passes' own p99s, reported beside. Beside the wall time each step's thread
CPU time is taken (its minimum likewise). ROS-free.
"""

from __future__ import annotations

import tempfile
import time

import numpy as np

from torque_control.laws import law_class, law_names
from torque_control.torque_qp import TorqueQP
from torque_control_sim.experiment import prepare_run
from torque_control_sim.generated_arms import write_arm
from torque_control_sim.scenarios import build_scenario

PASSES = 5  # 3 left the per-step minima's p99 at 62-77 us for the same law in runs minutes apart
QP_VARIANTS = (None, ("identity", "primal"), ("identity", "dual"),
               ("mass_inverse", "primal"), ("mass_inverse", "dual"))
TARGET_NO_QP, TARGET_QP = 50.0, 100.0  # p99 <= this x RNEA p99
ARMS = ("iiwa", "arm6")
# The adaptive laws are also timed on their own closed-loop run of this scenario: another
# law's states freeze their tracking gradient, their own run exercises the consistency
# repairs (the same computation as in the loop: each step is told the applied torque).
OWN_RUN_SCENARIO = "payload"


def _percentiles(ns: np.ndarray, cpu_ns: np.ndarray) -> dict:
    """Of (passes, steps) times [ns]: percentiles of the per-step minima, and the raw p99."""
    us = ns.min(axis=0) / 1e3
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "cpu_p99_us": float(np.percentile(cpu_ns.min(axis=0) / 1e3, 99)),
            "raw_p99_us": float(np.median(np.percentile(ns / 1e3, 99, axis=1)))}


def recorded_states(steps: int, robot: str = "iiwa", law: str = "computed_torque",
                    scenario_name: str = "saturation"):
    scenario = build_scenario(scenario_name, robot)
    run = prepare_run(law, scenario, steps * 1e-3)
    try:
        result = run.simulate()
    finally:
        run.close()
    return scenario, result


def time_rnea(model, result, passes: int = PASSES) -> dict:
    ns, cpu = np.empty((2, passes, len(result.t)), dtype=np.int64)
    zero = np.zeros(model.n)
    for p in range(passes):
        for k in range(len(result.t)):
            c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
            model.inverse_dynamics(result.q[k], result.v[k], zero)
            ns[p, k], cpu[p, k] = time.perf_counter_ns() - t0, time.thread_time_ns() - c0
    return _percentiles(ns, cpu)


def _one_pass(name: str, scenario, result, variant, ns, cpu):
    """Time one pass with a fresh law (and QP) into ns, cpu; returns them."""
    run = prepare_run(name, scenario, len(result.t) * 1e-3)
    run.close()  # only the law and its designed gains are needed
    law = run.law
    qp = None if variant is None else TorqueQP(scenario.nominal, variant[0], variant[1],
                                               -scenario.torque_limits, scenario.torque_limits)
    t, q, v, q_d, v_d, a_d = result.t, result.q, result.v, result.q_d, result.v_d, result.a_d
    applied = result.tau_applied
    for k in range(len(t)):
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        tau = law.compute(t[k], q[k], v[k], q_d[k], v_d[k], a_d[k])
        if qp is not None:
            qp.solve(q[k], tau)
        law.observe_applied(applied[k])  # the torque that made the next recorded state
        ns[k], cpu[k] = time.perf_counter_ns() - t0, time.thread_time_ns() - c0
    return law, qp


def time_law(name: str, scenario, result, variant, passes: int = PASSES) -> dict:
    ns, cpu = np.empty((2, passes, len(result.t)), dtype=np.int64)
    for p in range(passes):
        law, qp = _one_pass(name, scenario, result, variant, ns[p], cpu[p])
    out = _percentiles(ns, cpu)
    estimate = getattr(law, "estimate", None)
    if estimate is not None:  # the adaptive laws' repairs and frozen steps (of one pass)
        out["repairs"], out["frozen_steps"] = int(estimate.repairs), int(estimate.frozen)
    if qp is not None:
        out["fallbacks"] = int(qp.fallbacks)
        out["steps_with_active_limits"] = int(qp.steps_with_active_limits)
    return out


def target(qp_label: str) -> float:
    return TARGET_NO_QP if qp_label == "none" else TARGET_QP


def _judge(row: dict, rnea_p99: float) -> dict:
    """The row's p99 against its target (in place; returned)."""
    row["p99_over_rnea_p99"] = row["p99_us"] / rnea_p99
    row["target_ratio"] = target(row["qp"])
    row["met"] = bool(row["p99_over_rnea_p99"] <= row["target_ratio"])
    return row


def run(steps: int = 10_000, progress=print, passes: int = PASSES) -> dict:
    rnea, rows, own = {}, [], []
    with tempfile.TemporaryDirectory() as tmp:
        for arm in ARMS:
            robot = arm if arm == "iiwa" else write_arm(tmp, arm)
            scenario, result = recorded_states(steps, robot)
            # RNEA timed again before each law's rows; the limit is the median of those
            # p99s, so one disturbed pass of a 2 us call does not move every target
            rnea_passes, arm_rows = [], []
            for name in law_names():
                rnea_passes.append(time_rnea(scenario.nominal, result, passes))
                for variant in QP_VARIANTS:
                    label = "none" if variant is None else f"{variant[0]}/{variant[1]}"
                    arm_rows.append({"robot": arm, "law": name, "qp": label,
                                     **time_law(name, scenario, result, variant, passes)})
            rnea[arm] = {key: float(np.median([r[key] for r in rnea_passes]))
                         for key in rnea_passes[0]}
            rnea[arm]["p99_us_passes"] = [r["p99_us"] for r in rnea_passes]
            for row in arm_rows:
                _judge(row, rnea[arm]["p99_us"])
                progress(f"  compute {arm:5s} {row['law']:27s} qp={row['qp']:20s} p50 "
                         f"{row['p50_us']:7.1f} us  p99 {row['p99_us']:7.1f} us "
                         f"({row['p99_over_rnea_p99']:.0f}x RNEA p99)")
            rows += arm_rows
            own += _own_runs(arm, robot, steps, passes, rnea[arm]["p99_us"], progress)
    return {"steps": steps, "passes": passes, "rnea": rnea, "laws": rows,
            "own_runs": {"scenario": OWN_RUN_SCENARIO, "laws": own}}


def _own_runs(arm, robot, steps, passes, rnea_p99, progress) -> list[dict]:
    rows = []
    for name in law_names():
        if "estimate" not in law_class(name).STATE_PARTS:
            continue
        scenario, result = recorded_states(steps, robot, name, OWN_RUN_SCENARIO)
        row = _judge({"robot": arm, "law": name, "qp": "none",
                      **time_law(name, scenario, result, None, passes)}, rnea_p99)
        progress(f"  compute {arm:5s} {name:27s} own {OWN_RUN_SCENARIO} run: p50 "
                 f"{row['p50_us']:7.1f} us  p99 {row['p99_us']:7.1f} us "
                 f"({row['p99_over_rnea_p99']:.0f}x RNEA p99), {row['repairs']} repairs")
        rows.append(row)
    return rows
