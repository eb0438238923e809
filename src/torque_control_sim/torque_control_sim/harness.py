"""The closed loop without ROS: reset, then per step state, sample, `law.compute`, optional
`torque_qp.solve`, `plant.step`, `law.observe_applied`; an order the lockstep ROS nodes
reproduce to 1e-9 (docs/math.md section 15). The law is used as given (reset it first)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from torque_control.errors import TorqueControlError
from torque_control.metrics import Metrics, tracking_metrics


@dataclass
class SimResult:
    """(K,) times [s] and (K, n) series; `signals` holds the law's `state()` per step."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    tau_cmd: np.ndarray       # what the law (and the QP) commanded [N m]
    tau_applied: np.ndarray   # what the actuators applied after clipping [N m]
    metrics: Metrics
    signals: dict = field(default_factory=dict)


def simulate(law, plant, trajectory, duration: float | None = None, torque_qp=None,
             record_state: bool = True,
             progress: Callable[[float], None] | None = None) -> SimResult:
    """Run the loop for `duration` [s] (default: the trajectory's); `progress(fraction)` every
    10 % of the steps."""
    duration = trajectory.duration if duration is None else duration
    steps = int(round(duration / plant.dt))
    if steps < 1:
        raise TorqueControlError(f"duration {duration} s is shorter than one plant step "
                                 f"({plant.dt} s)")
    n = plant.n
    series = {k: np.empty((steps, n)) for k in ("q", "v", "q_d", "v_d", "a_d", "tau_cmd",
                                                "tau_applied")}
    times = np.empty(steps)
    signals: dict[str, np.ndarray] = {}
    report_every = max(1, steps // 10)

    q0, v0, _ = trajectory.sample(0.0)
    plant.reset(q0, v0)
    for k in range(steps):
        t, q, v = plant.state()
        q_d, v_d, a_d = trajectory.sample(t)
        tau = law.compute(t, q, v, q_d, v_d, a_d)
        if torque_qp is not None:
            tau = torque_qp.solve(q, tau)
        plant.step(tau)
        law.observe_applied(plant.applied_torque)

        times[k] = t
        for name, value in (("q", q), ("v", v), ("q_d", q_d), ("v_d", v_d), ("a_d", a_d),
                            ("tau_cmd", tau), ("tau_applied", plant.applied_torque)):
            series[name][k] = value
        if record_state:
            _record(signals, law.state(), k, steps)
        if progress is not None and (k + 1) % report_every == 0:
            progress((k + 1) / steps)

    limits = plant.torque_limits
    metrics = tracking_metrics(plant.dt, series["q"], series["q_d"], series["tau_cmd"],
                               series["tau_applied"], -limits, limits)
    return SimResult(t=times, metrics=metrics, signals=signals, **series)


def _record(signals: dict, state: dict, k: int, steps: int) -> None:
    """Store the law's signals of step k; arrays are allocated at the first step."""
    for name, value in state.items():
        value = np.asarray(value, dtype=float)
        if name not in signals:
            signals[name] = np.full((steps,) + value.shape, np.nan)
        signals[name][k] = value
