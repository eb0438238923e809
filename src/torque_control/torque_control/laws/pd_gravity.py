"""PD + gravity compensation (baseline)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..gains import Gains, gain_field
from . import register
from .base import ControlLaw


@dataclass(frozen=True)
class PDGravityGains(Gains):
    kp: float | tuple = gain_field(400.0, "Kp, position gain [N m/rad]")
    kv: float | tuple = gain_field(40.0, "Kv, velocity gain [N m s/rad]")


@register
class PDGravity(ControlLaw):
    """tau = Kp e + Kv ed + g^(q), with e = q_d - q, ed = v_d - v.

    Converges to set points (v_d = 0) with an exact gravity model; tracks with a lag otherwise.
    """

    name = "pd_gravity"
    Gains = PDGravityGains

    def _configure(self) -> None:
        self.kp = self.gains.vector("kp", self.n)
        self.kv = self.gains.vector("kv", self.n)

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        return self.kp * (q_d - q) + self.kv * (v_d - v) + self.model.gravity(q)
