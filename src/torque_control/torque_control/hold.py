"""The driver's hold: what an arm's driver commands when it has no fresh command.

    tau = g(q) + M(q) (kp (q_h - q) - kd v)

with the driver's nominal model (M, g; an unknown payload is not in it) and q_h the position
at the hold's start. Per joint the error e = q_h - q then follows e'' = -kp e - kd e' (the
nominal model exact); a gravity error dg of the model leaves e = M^-1 dg / kp, so kp is what
keeps an unknown payload up: the iiwa's 3 kg payload scenario has |M^-1 dg| up to 342
rad/s^2 (joint 6), 0.014 rad at the default kp. The gains are acceleration-level, so the
sampled-loop bounds of `gain_limits` (kd T < 2, kp T < 2 kd, kp T^2 + 2 kd T < 4) apply
as they are; a hold that would break them is refused.

With `torque_limits` the feedback is scaled down uniformly, tau = g + s M a with the largest
s in [0, 1] that keeps |tau| within them: the acceleration keeps its direction. (A per-joint
clip of M a turns it, and a coupled arm stopped from speed then wanders off: the Panda from
1 rad/s went 0.27-1.3 rad instead of stopping within 0.05 rad.)
"""

from __future__ import annotations

import numpy as np

from .errors import GainError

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
        self.kp, self.kd = float(stiffness), float(damping)
        self.q_hold: np.ndarray | None = None

    def start(self, q: np.ndarray) -> None:
        self.q_hold = np.array(q, dtype=float)

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self.q_hold is None:
            self.start(q)
        a = self.kp * (self.q_hold - q) - self.kd * v
        gravity, feedback = self.model.gravity(q), self.model.mass_matrix(q) @ a
        if self.torque_limits is not None:
            feedback *= feedback_scale(gravity, feedback, self.torque_limits)
        return gravity + feedback


def feedback_scale(base: np.ndarray, feedback: np.ndarray, limits: np.ndarray) -> float:
    """The largest s in [0, 1] with |base + s feedback| <= limits (0 when base alone is not)."""
    size = np.abs(feedback)
    moving = size > 0.0
    if not np.any(moving):
        return 1.0
    room = (limits[moving] - np.sign(feedback[moving]) * base[moving]) / size[moving]
    return float(np.clip(np.min(room), 0.0, 1.0))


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
