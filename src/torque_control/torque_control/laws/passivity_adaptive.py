"""Passivity-based adaptive control (Slotine-Li): no measured acceleration, no M^ inverse."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..gains import TorquePDGains
from . import register
from ._adaptation_gains import SLOTINE_LI_ADAPTATION_BANDWIDTH, AdaptationGains
from ._adaptive import ParameterEstimate, WithParameterEstimate
from ._friction_estimate import FrictionEstimate
from ._prediction_error import PredictionError
from ._slotine_li import SlotineLi
from .base import ControlLaw


@dataclass(frozen=True)
class PassivityAdaptiveGains(AdaptationGains, TorquePDGains):
    # Gamma and the box are designed per body (`design.default_gains`): one Gamma = 1 on
    # every entry let the iiwa's light distal inertias run off (5 rad error after 0.8 s).
    adaptation_bandwidth: ClassVar[float] = SLOTINE_LI_ADAPTATION_BANDWIDTH


@register
class PassivityAdaptive(WithParameterEstimate, ControlLaw):
    """tau = Y(q, v, v_r, a_r) pi^ + Y_f(v) theta_f^ + Kp e + Kv ed, pi^_dot = Gamma^-1 Y^T r,
    theta_f^_dot = Gamma_f^-1 Y_f^T r (docs/math.md sections 6, 17), plus the prediction-error
    term when prediction_rate > 0; pi^ in the box, theta_f^ >= 0.
    V = 1/2 r^T M r + e^T Kp e + 1/2 pi~^T Gamma pi~, pi~ = pi^ - reference_pi."""

    name = "passivity_adaptive"
    default_qp_weighting = "identity"  # clipping: the QPs measured worse (docs/math.md 7)
    Gains = PassivityAdaptiveGains
    STATE = ("reference_pi",)
    STATE_PARTS = ("estimate", "prediction", "slotine_li", "friction_estimate")

    def __init__(self, model, gains=None, friction=None):
        # box only: no M^^-1 here, and the consistency repair measured worse (ParameterEstimate)
        self.estimate = ParameterEstimate(model.pi, physically_consistent=False)
        self.reference_pi = model.pi.copy()
        self.prediction = PredictionError(model)
        self.friction_estimate = FrictionEstimate(model.n)
        super().__init__(model, gains, friction)

    def _configure(self) -> None:
        self.slotine_li = SlotineLi(self.gains.vector("kp", self.n),
                                    self.gains.vector("kv", self.n))
        self.estimate.configure(self.gains, self.n)
        self.friction_estimate.configure(self.gains.friction_rate_viscous,
                                         self.gains.friction_rate_coulomb)

    def reset(self) -> None:
        self.estimate.reset()
        self.prediction.reset()
        self.friction_estimate.reset()

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        dt = self.estimate.advance(t)
        v_r, a_r = self.slotine_li.update(q, v, q_d, v_d, a_d)
        Y = self.model.slotine_li_regressor(q, v, v_r, a_r)
        self.estimate.set_rate(self.estimate.gamma_inv * (Y.T @ self.slotine_li.r),
                               self.prediction.rate(q, v, dt, self.estimate, self.gains))
        return self._with_friction(Y @ self.estimate.pi_hat + self.slotine_li.feedback(), q, v,
                                   self.slotine_li.r, dt)

    def lyapunov(self) -> float:
        return self.slotine_li.lyapunov(self.model) + 0.5 * self.estimate.lyapunov_term(
            self.reference_pi)

    def lyapunov_torque_gradient(self) -> np.ndarray:
        """g = -r (docs/math.md section 7)."""
        return self.slotine_li.torque_gradient()

    def state(self) -> dict:
        return {"V": self.lyapunov(), "pi_hat": self.estimate.pi_hat.copy(),
                "prediction_error_norm": self.prediction.norm}
