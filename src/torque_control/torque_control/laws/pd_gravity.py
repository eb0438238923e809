"""PD + gravity compensation (baseline)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..gains import TorquePDGains
from . import register
from .base import ControlLaw


@dataclass(frozen=True)
class PDGravityGains(TorquePDGains):
    pass


@register
class PDGravity(ControlLaw):
    """tau = Kp e + Kv ed + g^(q) + tau_f^(v) (docs/math.md section 8); V = 1/2 v^T M v +
    1/2 e^T Kp e."""

    name = "pd_gravity"
    default_qp_weighting = "identity"  # clipping: the QPs measured worse (docs/math.md 7)
    Gains = PDGravityGains
    STATE = ("_q", "_v", "_e")

    def _configure(self) -> None:
        self.kp = self.gains.vector("kp", self.n)
        self.kv = self.gains.vector("kv", self.n)

    def reset(self) -> None:
        self._q, self._v, self._e = (np.zeros(self.n) for _ in range(3))

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        self._q[:], self._v[:], self._e[:] = q, v, q_d - q
        return self._friction_torque(self.kp * self._e + self.kv * (v_d - v)
                                     + self.model.gravity(q), v)

    def lyapunov(self) -> float:
        M = self.model.mass_matrix(self._q)
        return float(0.5 * self._v @ M @ self._v + 0.5 * self._e @ (self.kp * self._e))

    def lyapunov_torque_gradient(self) -> np.ndarray:
        """g = v: V_dot = v^T (tau - g) + ... (docs/math.md section 8)."""
        return self._v.copy()
