"""Passivity-based control (Slotine-Li) with a known model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..gains import TorquePDGains
from . import register
from ._slotine_li import SlotineLi
from .base import ControlLaw


@dataclass(frozen=True)
class PassivityGains(TorquePDGains):
    pass


@register
class Passivity(ControlLaw):
    """tau = M(q) a_r + C(q, v) v_r + g(q) + tau_f^(v) + Kv r (docs/math.md section 4);
    V = 1/2 r^T M r + e^T Kp e."""

    name = "passivity"
    default_qp_weighting = "identity"  # clipping: the QPs measured worse (docs/math.md 7)
    Gains = PassivityGains
    STATE_PARTS = ("slotine_li",)

    def _configure(self) -> None:
        self.slotine_li = SlotineLi(self.gains.vector("kp", self.n),
                                    self.gains.vector("kv", self.n))

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        v_r, a_r = self.slotine_li.update(q, v, q_d, v_d, a_d)
        m = self.model
        # RNEA with zero velocity is M a_r + g: no explicit M needed.
        return self._friction_torque(m.inverse_dynamics(q, np.zeros(self.n), a_r)
                                     + m.coriolis_matrix(q, v) @ v_r
                                     + self.slotine_li.feedback(), v)

    def lyapunov(self) -> float:
        return self.slotine_li.lyapunov(self.model)

    def lyapunov_torque_gradient(self) -> np.ndarray:
        """g = -r (docs/math.md section 7)."""
        return self.slotine_li.torque_gradient()
