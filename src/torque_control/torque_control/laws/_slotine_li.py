"""Reference signals and Lyapunov function shared by the three passivity-based laws."""

from __future__ import annotations

import numpy as np

from .base import copied_attributes, put_attributes


class SlotineLi:
    """Lambda = Kv^-1 Kp; v_r = v_d + Lambda e, a_r = a_d + Lambda ed, r = ed + Lambda e;
    V = 1/2 r^T M r + e^T Kp e (docs/math.md section 4)."""

    def __init__(self, kp: np.ndarray, kv: np.ndarray):
        self.kp, self.kv, self.lam = kp, kv, kp / kv
        n = len(kp)
        self.e, self.ed, self.r, self.q = (np.zeros(n) for _ in range(4))

    def get_state(self) -> dict:
        return copied_attributes(self, ("e", "ed", "r", "q"))

    def set_state(self, state: dict) -> None:
        put_attributes(self, state)

    def update(self, q, v, q_d, v_d, a_d) -> tuple[np.ndarray, np.ndarray]:
        """Store e, ed, r of this state; return (v_r, a_r)."""
        self.q[:] = q
        np.subtract(q_d, q, out=self.e)
        np.subtract(v_d, v, out=self.ed)
        self.r[:] = self.ed + self.lam * self.e
        return v_d + self.lam * self.e, a_d + self.lam * self.ed

    def feedback(self) -> np.ndarray:
        """Kp e + Kv ed (= Kv r)."""
        return self.kp * self.e + self.kv * self.ed

    def torque_gradient(self) -> np.ndarray:
        """g = dV_dot/dtau = -r: M r_dot = tau_0 - tau + ... for an applied torque tau."""
        return -self.r

    def lyapunov(self, model) -> float:
        return float(0.5 * self.r @ model.mass_matrix(self.q) @ self.r
                     + self.e @ (self.kp * self.e))
