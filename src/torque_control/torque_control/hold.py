"""The driver's hold, tau = g(q) + M(q) (kp (q_h - q) - kd v); within `torque_limits` the
torque closest to it in the M^-1 metric (docs/math.md section 13)."""

from __future__ import annotations

import numpy as np

from .errors import GainError
from .torque_qp import TorqueQP

DEFAULT_STIFFNESS = 25000.0  # [1/s^2] kp: omega = 158 rad/s
DEFAULT_DAMPING = 320.0      # [1/s] kd: about 2 omega (critically damped)


class Hold:
    """`start(q)` fixes q_h; `torque(q, v)` is the hold torque [N m]."""

    def __init__(self, model, stiffness: float = DEFAULT_STIFFNESS,
                 damping: float = DEFAULT_DAMPING, period: float = 1e-3, torque_limits=None):
        check_hold_gains(stiffness, damping, period)
        self.model = model
        self.torque_limits = (None if torque_limits is None else
                              np.broadcast_to(np.asarray(torque_limits, float), (model.n,)))
        self.qp = (None if torque_limits is None else  # built once: one dual solve per step
                   TorqueQP(model, "mass_inverse", "dual", -self.torque_limits,
                            self.torque_limits))
        self.kp, self.kd = float(stiffness), float(damping)
        self.q_hold: np.ndarray | None = None

    def start(self, q: np.ndarray) -> None:
        self.q_hold = np.array(q, dtype=float)

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self.q_hold is None:
            self.start(q)
        a = self.kp * (self.q_hold - q) - self.kd * v
        tau = self.model.gravity(q) + self.model.mass_matrix(q) @ a
        return tau if self.qp is None else self.qp.solve(q, tau)


def check_hold_gains(stiffness: float, damping: float, period: float) -> None:
    """Raise GainError unless kp >= 0, kd > 0 and the sampled loop at `period` [s] is stable
    (docs/math.md section 12)."""
    kp, kd, T = float(stiffness), float(damping), float(period)
    if not (kp >= 0.0 and kd > 0.0 and np.isfinite(kp) and np.isfinite(kd)):
        raise GainError(f"hold: stiffness {kp:g} 1/s^2 must be >= 0 and damping {kd:g} 1/s "
                        "> 0, both finite")
    for condition, bad in (("kd T < 2", kd * T >= 2.0), ("kp T < 2 kd", kp * T >= 2.0 * kd),
                           ("kp T^2 + 2 kd T < 4", kp * T * T + 2.0 * kd * T >= 4.0)):
        if bad:
            raise GainError(f"hold: stiffness {kp:g} 1/s^2, damping {kd:g} 1/s would make the "
                            f"hold unstable at dt = {T:g} s (stable needs {condition})")
