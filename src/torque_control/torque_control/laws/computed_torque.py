"""Inverse dynamics (computed torque) with the controller's model, the baseline."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..gains import AccelerationPDGains
from ..lyapunov import lyapunov_matrix
from . import register
from .base import ControlLaw


@dataclass(frozen=True)
class ComputedTorqueGains(AccelerationPDGains):
    pass


@register
class ComputedTorque(ControlLaw):
    """tau = M^(q) y + C^(q, v) v + g^(q),  y = a_d + Kv ed + Kp e  (docs/math.md section 1).

    With an exact model the error obeys edd + Kv ed + Kp e = 0; V = zeta^T P zeta with
    zeta = [e; ed] and A^T P + P A = -I decreases as -zeta^T zeta.
    """

    name = "computed_torque"
    Gains = ComputedTorqueGains
    STATE = ("_zeta",)

    def _configure(self) -> None:
        self.kp = self.gains.vector("kp", self.n)
        self.kv = self.gains.vector("kv", self.n)
        self.P = lyapunov_matrix(self.kp, self.kv)

    def reset(self) -> None:
        self._zeta = np.zeros(2 * self.n)

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        e, ed = q_d - q, v_d - v
        self._zeta[:self.n], self._zeta[self.n:] = e, ed
        return self.model.inverse_dynamics(q, v, a_d + self.kv * ed + self.kp * e)

    def lyapunov(self) -> float:
        return float(self._zeta @ self.P @ self._zeta)
