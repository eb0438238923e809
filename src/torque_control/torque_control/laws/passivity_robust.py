"""Passivity-based robust control (docs/math.md section 5)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import ClassVar

import math

import numpy as np

from .. import bounds
from ..friction import JointFriction
from ..gains import TorquePDGains, gain_field
from ..lyapunov import boundary_layer, implicit_sign
from . import register
from ._slotine_li import SlotineLi
from .base import ControlLaw
from .robust_inverse_dynamics import ROBUST_TERMS

LAYER_MARGIN = 5.0  # eps of the boundary layer, times its stability limit (`design`)


@functools.cache
def _dsygv():
    from scipy.linalg import lapack  # on first use: scipy.linalg's import is ~0.3 s of a start

    return lapack.dsygv


@dataclass(frozen=True)
class PassivityRobustGains(TorquePDGains):
    # Designed (`design`) from the stated uncertainty (`from_uncertainty`).
    rho: float = gain_field(0.0, "rho >= ||pi - pi_0||, bound on the parameter error",
                            lower_inclusive=True, per_joint=False)
    robust_term: str = gain_field("implicit", "discretization of rho w/||w||: implicit "
                                  "(backward Euler, no chattering) or boundary_layer (the "
                                  "text's (rho/eps) w inside ||w|| <= eps)",
                                  choices=ROBUST_TERMS)
    # Inside the layer (rho/eps) Y Y^T is a gain on r, and lambda_max(M^-1 Y Y^T) reaches 7e5
    # on the iiwa's standard motion: the 1 kHz loop diverged there at rho/eps = 5e-4 and
    # 1e-3 and held at 3e-4. The design sets eps from the model (`design`);
    # this cap is what the implicit term removes.
    eps: float = gain_field(1.0, "boundary layer thickness on ||Y^T r||", per_joint=False)
    eps_floor: ClassVar[float] = 1e-6  # the designed eps when rho = 0 (no robust term)
    period: float = gain_field(1e-3, "loop period dt of the implicit step [s]",
                               per_joint=False, upper=1.0)
    friction_rho: float = gain_field(0.0, "rho_f >= ||theta_f - theta_f^||, bound on the "
                                     "friction coefficients' error (0: no friction term)",
                                     lower_inclusive=True, per_joint=False)

    @classmethod
    def from_uncertainty(cls, model, parameter_range: float = 0.1,
                         payload_mass_max: float = 0.0, payload_radius: float = 0.0, **others):
        """rho = ||pi - pi_0|| at the farthest corner of `bounds.parameter_box`."""
        lower, upper = bounds.parameter_box(model.pi, parameter_range, payload_mass_max,
                                            payload_radius)
        return cls(rho=bounds.parameter_error_bound(model.pi, lower, upper), **others)

    @classmethod
    def design(cls, model, context) -> "PassivityRobustGains":
        """rho from the stated uncertainty's box; eps (boundary layer) a fifth of the per-step
        stability limit (docs/math.md section 5)."""
        unc = context.uncertainty
        friction_rho = float(np.linalg.norm(np.concatenate(unc.friction_bounds(model.n))))
        g = cls.from_uncertainty(model, unc.relative_range, max(unc.payload_mass),
                                 float(np.linalg.norm(unc.payload_com)), period=context.dt,
                                 friction_rho=friction_rho, **cls.design_fields(model, context))
        return g.replace(eps=max(g.eps_floor, LAYER_MARGIN * math.hypot(g.rho, friction_rho)
                                 * context.dt * max_regressor_gain(model, context)))


def max_regressor_gain(model, context, samples: int = 300) -> float:
    """max lambda_max(M^-1 Y Y^T), Y = Y(q, v, v, a), over the joint space and the motion's
    velocity/acceleration range [1/(kg m^2) (N m / unit of pi)^2] (docs/math.md section 5)."""
    a_d = context.samples[2]
    qs, vs = bounds.sample_joint_space(model, samples, 1, context.velocity_range)
    accs = np.random.default_rng(2).uniform(-1.0, 1.0, qs.shape) * np.max(np.abs(a_d), axis=0)
    worst = 0.0
    for q, v, a in zip(qs, vs, accs):
        F = np.linalg.solve(np.linalg.cholesky(model.mass_matrix(q)), model.regressor(q, v, a))
        worst = max(worst, float(np.linalg.eigvalsh(F @ F.T)[-1]))
    return worst


@register
class PassivityRobust(ControlLaw):
    """tau = Y(q, v, v_r, a_r) pi^ + Kp e + Kv ed, pi^ = pi_0 + dpi (docs/math.md section 5):
    rho >= ||pi - pi_0||, w = Y^T r; dpi discretizes rho w/||w|| (`boundary_layer`: sat(w), or
    `implicit`: argmin_{||x|| <= rho} 1/2 x^T G x - w^T x, G = dt Y^T M^-1 Y). With
    friction_rho > 0, Y gets the friction columns Y_f(v), pi the friction coefficients
    theta_f^ (plus tau_f^ without them) and rho becomes sqrt(rho^2 + friction_rho^2).
    V = 1/2 r^T M r + e^T Kp e (M nominal); the error is UUB."""

    name = "passivity_robust"
    default_qp_weighting = "identity"  # clipping: the QPs measured worse (docs/math.md 7)
    Gains = PassivityRobustGains
    STATE = ("_dpi", "_w_norm", "_inside")
    STATE_PARTS = ("slotine_li",)

    def _configure(self) -> None:
        self.slotine_li = SlotineLi(self.gains.vector("kp", self.n),
                                    self.gains.vector("kv", self.n))
        self._implicit = self.gains.robust_term == "implicit"
        self._rho = math.hypot(self.gains.rho, self.gains.friction_rho)
        self._no_friction = JointFriction(self.n)

    def reset(self) -> None:
        self._dpi = np.zeros_like(self.model.pi)
        self._w_norm, self._inside = 0.0, True

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        v_r, a_r = self.slotine_li.update(q, v, q_d, v_d, a_d)
        Y = self.model.slotine_li_regressor(q, v, v_r, a_r)
        if self.gains.friction_rho > 0.0:  # the friction columns join the robust term
            return self._with_friction(q, v, Y)
        return self._friction_torque(self._robust(q, Y, self.model.pi), v)

    def _with_friction(self, q, v, Y) -> np.ndarray:
        friction = self._no_friction if self.friction is None else self.friction
        Y = np.hstack([Y, friction.regressor(v)])
        return self._robust(q, Y, np.concatenate([self.model.pi, friction.theta]))

    def _robust(self, q, Y, pi_0) -> np.ndarray:
        r = self.slotine_li.r
        w = Y.T @ r
        self._w_norm = math.sqrt(float(w @ w))
        if self._implicit:
            A = Y @ Y.T
            z, self._inside = self._implicit_term(q, A, r)
            self._dpi = Y.T @ z
            return Y @ pi_0 + A @ z + self.slotine_li.feedback()
        self._dpi, self._inside = boundary_layer(w, self._rho, self.gains.eps)
        return Y @ (pi_0 + self._dpi) + self.slotine_li.feedback()

    def _implicit_term(self, q, A, r):
        """(z, on the surface), dpi = Y^T z, solved in the range of Y^T (docs/math.md section 5)."""
        dt = self.gains.period
        lam, X, info = _dsygv()(A, self.model.mass_matrix(q), itype=1, jobz="V", uplo="L")
        if info:
            raise np.linalg.LinAlgError(f"M(q) not positive definite (dsygv info {info})")
        r_pred = r - dt * (X @ (X.T @ (self.slotine_li.kv * r)))  # M^-1 = X X^T
        s2 = dt * lam
        if not s2[0] > 1e-12 * s2[-1]:  # ascending: the smallest decides
            keep = s2 > 1e-12 * s2[-1]
            s2, X = s2[keep], X[:, keep]
        scaled = X * (math.sqrt(dt) / np.sqrt(s2))  # z = scaled @ x
        c = scaled.T @ (A @ r_pred)
        x, inside = implicit_sign(c, s2, None, self._rho)  # V = I in these coordinates
        return scaled @ x, inside

    def lyapunov(self) -> float:
        return self.slotine_li.lyapunov(self.model)

    def lyapunov_torque_gradient(self) -> np.ndarray:
        """g = -r (docs/math.md section 7)."""
        return self.slotine_li.torque_gradient()

    def describe(self) -> dict:
        return {"robust term": self.gains.robust_term}

    def state(self) -> dict:
        return {"V": self.lyapunov(), "dpi_norm": float(np.linalg.norm(self._dpi)),
                "Ytr_norm": self._w_norm, "in_boundary_layer": float(self._inside)}
