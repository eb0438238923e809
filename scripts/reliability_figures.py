"""Figures of docs/reliability.md (the core's part): each hostile state, after 20 valid ones,
then 50 valid ones, through `Controller` with the default adaptive law on the iiwa; compared
with a twin controller that never saw the hostile state. Run: python scripts/reliability_figures.py
"""

import numpy as np

from torque_control.controller import Controller
from torque_control.model import RobotModel
from torque_control.state_guard import StateRejected, default_margin
from torque_control.trajectories import hold

MS, NS = 1_000_000, 1_000_000_000
MODEL = RobotModel.from_urdf("iiwa")
LIM = MODEL.limits
Q = 0.3 * (LIM.upper + LIM.lower) + 0.1
ONE = np.eye(MODEL.n)[1]
LAWS = ("passivity_adaptive", "adaptive_inverse_dynamics", "computed_torque")
CASES = {
    "|q| = 1e308": (Q + 1e308 * ONE, 0 * Q, MS),
    "|v| = 1e308": (Q, 1e308 * ONE, MS),
    "q NaN": (np.where(ONE > 0, np.nan, Q), 0 * Q, MS),
    "v Inf": (Q, np.where(ONE > 0, np.inf, Q), MS),
    "q 1e3 rad": (Q + 1e3 * ONE, 0 * Q, MS),
    "q 1e6 rad": (Q + 1e6 * ONE, 0 * Q, MS),
    "q 1e150 rad": (Q + 1e150 * ONE, 0 * Q, MS),
    "q limit + margin + 1e-6": (np.where(ONE > 0, LIM.upper + default_margin(MODEL) + 1e-6, Q),
                                0 * Q, MS),
    "v 2.01 x limit": (Q, 2.01 * LIM.velocity * ONE, MS),
    "stamp zero": (Q, 0 * Q, None),
    "stamp backwards 5 ms": (Q, 0 * Q, -5 * MS),
    "stamp repeated": (Q, 0 * Q, 0),
    "stamp negative": (Q, 0 * Q, "neg"),
    "stamp +1000 s": (Q, 0 * Q, 1000 * NS),
}


def run(law, case):
    values = {"controller_type": law, "torque_limits": LIM.effort.tolist()}
    c, twin = Controller(MODEL, values), Controller(MODEL, values)
    rng = np.random.default_rng(0)
    states = [(k * MS, Q + rng.uniform(-0.2, 0.2, 7), rng.uniform(-0.5, 0.5, 7))
              for k in range(1, 72)]
    for x in (c, twin):
        x.set_trajectory(hold(Q, 10.0), 0)
    for s in states[:20]:
        c.compute(*s), twin.compute(*s)
    q, v, offset = CASES[case]
    last = c.guard.last_ns
    stamp = 0 if offset is None else -NS if offset == "neg" else last + offset
    try:
        c.compute(stamp, q, v)
        reason = "ANSWERED"
    except StateRejected as exc:
        reason = str(exc)
    dev, answered, top = 0.0, 0, 0.0
    for s in states[21:71]:
        tau = c.compute(*s)
        answered += 1
        dev = max(dev, float(np.max(np.abs(tau - twin.compute(*s)))))
        top = max(top, float(np.max(np.abs(tau) / LIM.effort)))
    finite = c.pi_hat is None or bool(np.all(np.isfinite(c.pi_hat)))
    return reason, answered, dev, finite, top


for case in CASES:
    rows = [run(law, case) for law in LAWS]
    reason = rows[0][0]
    print(f"| {case} | dropped: {reason} | " + " | ".join(
        f"{a}/50, {d:g} N m, pi^ {'finite' if f else 'NaN'}" for _, a, d, f, _ in rows) + " |")
