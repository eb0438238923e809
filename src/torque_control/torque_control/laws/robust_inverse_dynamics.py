"""Robust inverse dynamics: Lyapunov redesign of the outer loop with a boundary layer."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import bounds
from ..errors import GainError
from ..gains import AccelerationPDGains, gain_field
from ..lyapunov import boundary_layer, lyapunov_matrix
from . import register
from .base import ControlLaw


@dataclass(frozen=True)
class RobustInverseDynamicsGains(AccelerationPDGains):
    # Default: from_uncertainty(iiwa, qdd_max=10, inertia_scale=(0.9, 1.1), velocity_limit=2),
    # rounded up (test_gains checks it).
    rho: float = gain_field(9000.0, "constant part of rho, (alpha Q_M + M_M Phi) / (1 - alpha)"
                            " [rad/s^2]", lower_inclusive=True, per_joint=False)
    alpha: float = gain_field(0.112, "alpha >= ||M^-1 M^ - I|| (< 1): weight of the state"
                              " dependent part of rho", lower_inclusive=True, per_joint=False)
    # Inside the layer dy = (rho/eps) w adds (rho/eps) P22 ~ 1100 1/s of damping: the 1 kHz
    # loop needs it below 2/dt, i.e. eps > rho P22 dt / 2 ~ 0.06.
    eps: float = gain_field(0.1, "boundary layer thickness on ||B^T P zeta|| [rad/s]",
                            per_joint=False)

    def _validate_structure(self, n: int) -> None:
        if not self.alpha < 1.0:
            raise GainError(f"alpha: must be < 1 (the bound on ||M^-1 M^ - I||), got {self.alpha}")

    @classmethod
    def from_uncertainty(cls, model, qdd_max: float, payload_mass=(0.0, 0.0),
                         payload_com=(0.0, 0.0, 0.0), inertia_scale=(1.0, 1.0),
                         velocity_limit=None, samples: int = 500, seed: int = 0, **others):
        """rho and alpha from sampled bounds of `model` against the stated uncertainty.

        qdd_max = Q_M >= sup ||a_d||; velocity_limit: the |v| range sampled (default the
        model's limits). Raises GainError when alpha >= 1.
        """
        truths = bounds.uncertainty_models(model, payload_mass, payload_com, inertia_scale)
        b = bounds.inverse_dynamics_bounds(model, truths, samples, seed, velocity_limit)
        return cls(rho=b.rho(qdd_max), alpha=b.alpha, **others)


@register
class RobustInverseDynamics(ControlLaw):
    """tau = M^ y + C^ v + g^,  y = a_d + Kv ed + Kp e + dy  (MATH.md section 2).

    w = B^T P zeta;  dy = rho w/||w|| if ||w|| > eps else (rho/eps) w, with
    rho = rho_0 + alpha/(1 - alpha) ||Kv ed + Kp e||  (rho_0 = (alpha Q_M + M_M Phi)/(1 - alpha)).
    Outside the boundary layer V = zeta^T P zeta decreases; the error stays bounded inside.
    """

    name = "robust_inverse_dynamics"
    Gains = RobustInverseDynamicsGains

    def _configure(self) -> None:
        self.kp = self.gains.vector("kp", self.n)
        self.kv = self.gains.vector("kv", self.n)
        self.P = lyapunov_matrix(self.kp, self.kv)
        self._BtP = self.P[self.n:]  # B^T P: the lower block row
        self._alpha_gain = self.gains.alpha / (1.0 - self.gains.alpha)

    def reset(self) -> None:
        self._zeta = np.zeros(2 * self.n)
        self._dy = np.zeros(self.n)
        self._w_norm, self._rho, self._inside = 0.0, self.gains.rho, True

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        e, ed = q_d - q, v_d - v
        self._zeta[:self.n], self._zeta[self.n:] = e, ed
        feedback = self.kv * ed + self.kp * e
        w = self._BtP @ self._zeta
        self._rho = self.gains.rho + self._alpha_gain * float(np.linalg.norm(feedback))
        self._dy, self._inside = boundary_layer(w, self._rho, self.gains.eps)
        self._w_norm = float(np.linalg.norm(w))
        return self.model.inverse_dynamics(q, v, a_d + feedback + self._dy)

    def lyapunov(self) -> float:
        return float(self._zeta @ self.P @ self._zeta)

    def state(self) -> dict:
        return {"V": self.lyapunov(), "dy_norm": float(np.linalg.norm(self._dy)),
                "BtPzeta_norm": self._w_norm, "rho": self._rho,
                "in_boundary_layer": float(self._inside)}
