"""The driver's hold: what an arm's driver commands when it has no fresh command.

    tau = g(q) + M(q) (kp (q_h - q) - kd v)

with the driver's nominal model (M, g; an unknown payload is not in it) and q_h the position
at the hold's start. Per joint the error e = q_h - q then follows e'' = -kp e - kd e' (the
nominal model exact); a gravity error dg of the model leaves e = M^-1 dg / kp, so kp is what
keeps an unknown payload up: the iiwa's 3 kg payload scenario has |M^-1 dg| up to 342
rad/s^2 (joint 6), 0.014 rad at the default kp. The gains are acceleration-level, so the
sampled-loop bounds of `gain_limits` (kd T < 2, kp T < 2 kd, kp T^2 + 2 kd T < 4) apply
as they are; a hold that would break them is refused.

With `torque_limits` the torque is the achievable one closest to it in the kinetic-energy
metric (Gauss' least constraint, `TorqueQP` "mass_inverse", exact active-set "dual"):

    min (tau - tau_h)^T M^-1 (tau - tau_h)   s.t.   |tau| <= torque_limits,

tau_h = g + M a the hold's torque: the acceleration closest to a in the M metric that the
limits allow: the saturated joints at their limits, the others given what brings the
acceleration closest through the coupling M (a tau_h within the limits is kept). Before, the
feedback was scaled down uniformly (tau = g + s M a, s in [0, 1]): one saturated joint then
took the stiffness of all of them, and the Panda's disturbance pulses (in 2 s: 75 N m on
joint 2, which has 87 N m and needs 101 N m with gravity; 14-15 N m on the 12 N m joints 6
and 7) made it drift 0.41-0.70 rad at rest (0.016-0.024 rad now). A per-joint clip of tau
turns the acceleration instead, and a coupled arm wanders off (0.048-0.085 rad there).
"""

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
    """Raise GainError unless kp >= 0, kd > 0 and the hold's sampled loop at `period` is
    stable (the acceleration-level bounds of `gain_limits`)."""
    kp, kd, T = float(stiffness), float(damping), float(period)
    if not (kp >= 0.0 and kd > 0.0 and np.isfinite(kp) and np.isfinite(kd)):
        raise GainError(f"hold: stiffness {kp:g} 1/s^2 must be >= 0 and damping {kd:g} 1/s "
                        "> 0, both finite")
    for condition, bad in (("kd T < 2", kd * T >= 2.0), ("kp T < 2 kd", kp * T >= 2.0 * kd),
                           ("kp T^2 + 2 kd T < 4", kp * T * T + 2.0 * kd * T >= 4.0)):
        if bad:
            raise GainError(f"hold: stiffness {kp:g} 1/s^2, damping {kd:g} 1/s would make the "
                            f"hold unstable at dt = {T:g} s (stable needs {condition})")
