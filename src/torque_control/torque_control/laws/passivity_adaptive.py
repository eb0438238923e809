"""Passivity-based adaptive control (Slotine-Li): no measured acceleration, no M^ inverse."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..gains import TorquePDGains, gain_field
from . import register
from ._adaptive import AdaptationGains, EstimatedParameters, ParameterEstimate
from ._slotine_li import SlotineLi
from .base import ControlLaw


@dataclass(frozen=True)
class PassivityAdaptiveGains(AdaptationGains, TorquePDGains):
    # With Gamma = 1 on the inertia entries the exact-model run from a 0.05 rad offset
    # diverged (5 rad error after 0.8 s): the light distal bodies' inertias ran off.
    gamma_inertia: float | tuple = gain_field(100.0, "Gamma entry of each body's inertia"
                                              " entries")


@register
class PassivityAdaptive(EstimatedParameters, ControlLaw):
    """tau = Y(q, v, v_r, a_r) pi^ + Kp e + Kv ed,  pi^_dot = Gamma^-1 Y^T r  (MATH.md 6).

    pi^ is projected onto the box of `ParameterEstimate`. Closed loop
    M r_dot + C r + Kv r = -Y pi~;  V = 1/2 r^T M r + e^T Kp e + 1/2 pi~^T Gamma pi~
    with pi~ = pi^ - reference_pi (default the nominal pi) and M nominal.
    """

    name = "passivity_adaptive"
    Gains = PassivityAdaptiveGains

    def __init__(self, model, gains=None):
        self.estimate = ParameterEstimate(model.pi)
        self.reference_pi = model.pi.copy()
        super().__init__(model, gains)

    def _configure(self) -> None:
        self.ref = SlotineLi(self.gains.vector("kp", self.n), self.gains.vector("kv", self.n))
        self.estimate.configure(self.gains, self.n)

    def reset(self) -> None:
        self.estimate.reset()

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        self.estimate.advance(t)
        v_r, a_r = self.ref.update(q, v, q_d, v_d, a_d)
        Y = self.model.slotine_li_regressor(q, v, v_r, a_r)
        self.estimate.rate[:] = self.estimate.gamma_inv * (Y.T @ self.ref.r)
        return Y @ self.estimate.pi_hat + self.ref.feedback()

    def lyapunov(self) -> float:
        return self.ref.lyapunov(self.model) + 0.5 * self.estimate.lyapunov_term(
            self.reference_pi)

    def state(self) -> dict:
        return {"V": self.lyapunov(), "pi_hat": self.estimate.pi_hat.copy()}
