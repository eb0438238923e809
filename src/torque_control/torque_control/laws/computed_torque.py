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
    """tau = M^(q) y + C^(q, v) v + g^(q) + tau_f^(v), y = a_d + Kv ed + Kp e (docs/math.md
    section 1);
    V = zeta^T P zeta, A^T P + P A = -I."""

    name = "computed_torque"
    Gains = ComputedTorqueGains
    default_qp_weighting = "mass_inverse"  # measured best of the QPs (docs/math.md 7)
    STATE = ("_zeta", "_q")

    def _configure(self) -> None:
        self.kp = self.gains.vector("kp", self.n)
        self.kv = self.gains.vector("kv", self.n)
        self.P = lyapunov_matrix(self.kp, self.kv)

    def reset(self) -> None:
        self._zeta = np.zeros(2 * self.n)
        self._q = np.zeros(self.n)

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        e, ed = q_d - q, v_d - v
        self._zeta[:self.n], self._zeta[self.n:] = e, ed
        self._q[:] = q
        return self._friction_torque(
            self.model.inverse_dynamics(q, v, a_d + self.kv * ed + self.kp * e), v)

    def lyapunov(self) -> float:
        return float(self._zeta @ self.P @ self._zeta)

    def lyapunov_torque_gradient(self) -> np.ndarray:
        """g = -2 M^-1 B^T P zeta (docs/math.md section 7)."""
        return -2.0 * np.linalg.solve(self.model.mass_matrix(self._q), self.P[self.n:] @ self._zeta)
