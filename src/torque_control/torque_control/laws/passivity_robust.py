"""Passivity-based robust control: nominal parameters plus a boundary-layer correction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import bounds
from ..gains import TorquePDGains, gain_field
from ..lyapunov import boundary_layer
from . import register
from ._slotine_li import SlotineLi
from .base import ControlLaw


@dataclass(frozen=True)
class PassivityRobustGains(TorquePDGains):
    # Default: from_uncertainty(iiwa) (inertia +-10 %, no payload), rounded up (test_gains checks).
    rho: float = gain_field(0.8, "rho >= ||pi - pi_0||, bound on the parameter error",
                            lower_inclusive=True, per_joint=False)
    # Inside the layer (rho/eps) Y Y^T is a gain on r, and lambda_max(M^-1 Y Y^T) reaches 7e5
    # on the iiwa's standard motion: the 1 kHz loop diverged there at rho/eps = 5e-4 and
    # 1e-3 and held at 3e-4 (rho = 3.05, the 3 kg payload's bound, with this eps).
    eps: float = gain_field(1e4, "boundary layer thickness on ||Y^T r||", per_joint=False)

    @classmethod
    def from_uncertainty(cls, model, parameter_range: float = 0.1,
                         payload_mass_max: float = 0.0, payload_radius: float = 0.0, **others):
        """rho = ||pi - pi_0|| at the farthest corner of `bounds.parameter_box`."""
        lower, upper = bounds.parameter_box(model.pi, parameter_range, payload_mass_max,
                                            payload_radius)
        return cls(rho=bounds.parameter_error_bound(model.pi, lower, upper), **others)


@register
class PassivityRobust(ControlLaw):
    """tau = Y(q, v, v_r, a_r) pi^ + Kp e + Kv ed, pi^ = pi_0 + dpi  (MATH.md section 5).

    w = Y^T r;  dpi = rho w/||w|| if ||w|| > eps else (rho/eps) w,  rho >= ||pi - pi_0||.
    Uniformly ultimately bounded error; V = 1/2 r^T M r + e^T Kp e (M nominal).
    """

    name = "passivity_robust"
    Gains = PassivityRobustGains

    def _configure(self) -> None:
        self.ref = SlotineLi(self.gains.vector("kp", self.n), self.gains.vector("kv", self.n))

    def reset(self) -> None:
        self._dpi = np.zeros_like(self.model.pi)
        self._w_norm, self._inside = 0.0, True

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        v_r, a_r = self.ref.update(q, v, q_d, v_d, a_d)
        Y = self.model.slotine_li_regressor(q, v, v_r, a_r)
        w = Y.T @ self.ref.r
        self._w_norm = float(np.linalg.norm(w))
        self._dpi, self._inside = boundary_layer(w, self.gains.rho, self.gains.eps)
        return Y @ (self.model.pi + self._dpi) + self.ref.feedback()

    def lyapunov(self) -> float:
        return self.ref.lyapunov(self.model)

    def state(self) -> dict:
        return {"V": self.lyapunov(), "dpi_norm": float(np.linalg.norm(self._dpi)),
                "Ytr_norm": self._w_norm, "in_boundary_layer": float(self._inside)}
