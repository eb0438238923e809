"""The adaptive laws' friction estimate theta_f^ = (b^, f_c^) (docs/math.md section 17)."""

from __future__ import annotations

import numpy as np

from ..friction import SMOOTHING_VELOCITY, friction_regressor
from .base import copied_attributes, put_attributes


class FrictionEstimate:
    """theta_f^ >= 0 by explicit Euler between calls, theta_f^_dot = Gamma_f^-1 Y_f(v)^T s (s the
    law's error signal), projected onto theta_f >= 0; it starts (reset, `set_friction`) at the
    model's friction (`friction.JointFriction.theta`, zero without one). Inactive, no cost,
    while both the rates and the start are zero."""

    def __init__(self, n: int):
        self.n = n
        self.start = np.zeros(2 * n)
        self.smoothing = SMOOTHING_VELOCITY
        self.gain = np.zeros(2 * n)  # Gamma_f^-1: viscous entries, then Coulomb
        self.theta = np.zeros(2 * n)
        self.rate = np.zeros(2 * n)
        self.active = False

    def configure(self, viscous_rate, coulomb_rate) -> None:
        """Gamma_f^-1 per joint; the estimate is kept."""
        self.gain = np.concatenate([np.broadcast_to(np.asarray(x, float), (self.n,))
                                    for x in (viscous_rate, coulomb_rate)])
        self._update_active()

    def set_friction(self, friction) -> None:
        """Start again from the model's (new) friction."""
        self.start = np.zeros(2 * self.n) if friction is None else friction.theta
        self.smoothing = SMOOTHING_VELOCITY if friction is None else friction.smoothing
        self.reset()
        self._update_active()

    def _update_active(self) -> None:
        self.active = bool(self.gain.any() or self.start.any())

    def reset(self) -> None:
        self.theta[:] = self.start
        self.rate[:] = 0.0

    def stop_rate(self) -> None:
        self.rate[:] = 0.0

    def torque(self, v: np.ndarray, s: np.ndarray, dt: float) -> np.ndarray:
        """theta_f^ += dt rate (projected), then the new rate from (v, s); Y_f(v) theta_f^ [N m].
        A non-finite estimate starts again from the model's friction."""
        theta = self.theta
        theta += dt * self.rate
        np.maximum(theta, 0.0, out=theta)
        total = float(theta.sum())
        if total - total != 0.0:
            theta[:] = self.start
        Y_f = friction_regressor(v, self.smoothing)
        self.rate = self.gain * (Y_f.T @ s)
        return Y_f @ theta

    def get_state(self) -> dict:
        return copied_attributes(self, ("theta", "rate"))

    def set_state(self, state: dict) -> None:
        put_attributes(self, state)
