"""Robust inverse dynamics: Lyapunov redesign of the outer loop (docs/math.md section 2)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .. import bounds
from ..errors import GainError
from ..gains import AccelerationPDGains, gain_field
from ..lyapunov import boundary_layer, error_dynamics, implicit_sign, lyapunov_matrix
from . import register
from .base import ControlLaw

ROBUST_TERMS = ("implicit", "boundary_layer")


def robust_lyapunov_matrix(kp: np.ndarray, kv: np.ndarray) -> np.ndarray:
    """P of A^T P + P A = -diag(Kp, I): the surface B^T P zeta = 0 is ed + (Kv/2) e = 0."""
    return lyapunov_matrix(kp, kv, np.diag(np.concatenate([kp, np.ones(len(kp))])))


@dataclass(frozen=True)
class RobustInverseDynamicsGains(AccelerationPDGains):
    # Designed (`design`) from the bounds of the stated uncertainty (`from_uncertainty`);
    # the class defaults are the exact model's (no robust term).
    rho: float = gain_field(0.0, "constant part of rho, (alpha Q_M + M_M Phi) / (1 - alpha)"
                            " [rad/s^2]", lower_inclusive=True, per_joint=False)
    alpha: float = gain_field(0.0, "alpha >= ||M^-1 M^ - I|| (< 1): weight of the state"
                              " dependent part of rho", lower_inclusive=True, per_joint=False)
    robust_term: str = gain_field("implicit", "discretization of rho w/||w||: implicit "
                                  "(backward Euler, no chattering) or boundary_layer (the "
                                  "text's (rho/eps) w inside ||w|| <= eps)",
                                  choices=ROBUST_TERMS)
    # Boundary layer: inside it dy = (rho/eps) w adds (rho/eps) P22 of damping; the 1 kHz
    # loop needs eps > (1 + alpha) rho ||P22|| dt / 2 (the design takes twice that).
    eps: float = gain_field(0.1, "boundary layer thickness on ||B^T P zeta|| [rad/s]",
                            per_joint=False)
    mass_model: str = gain_field("nominal", "M^: nominal (the model's M(q)) or "
                                 "scaled_identity (mass_scale I, chosen when the nominal M^ "
                                 "gives alpha >= 1)", choices=bounds.MASS_MODELS)
    mass_scale: float = gain_field(1.0, "c of M^ = c I (scaled_identity) [kg m^2]",
                                   per_joint=False)
    period: float = gain_field(1e-3, "loop period dt of the implicit step [s]",
                               per_joint=False, upper=1.0)

    def _validate_structure(self, n: int) -> None:
        if not self.alpha < 1.0:
            raise GainError(f"alpha: must be < 1 (the bound on ||M^-1 M^ - I||), got {self.alpha}")

    @classmethod
    def from_uncertainty(cls, model, qdd_max: float, payload_mass=(0.0, 0.0),
                         payload_com=(0.0, 0.0, 0.0), inertia_scale=(1.0, 1.0),
                         velocity_limit=None, samples: int = 500, seed: int = 0,
                         friction_error: float = 0.0, **others):
        """rho, alpha, M^ from `bounds.inverse_dynamics_bounds`; qdd_max = Q_M [rad/s^2],
        velocity_limit the |v| sampled [rad/s]; friction_error >= ||tau_f~|| [N m] adds to
        Phi. Raises GainError if no M^ gives alpha < 1."""
        truths = bounds.uncertainty_models(model, payload_mass, payload_com, inertia_scale)
        b = bounds.inverse_dynamics_bounds(model, truths, samples, seed, velocity_limit)
        b = dataclasses.replace(b, Phi=b.Phi + friction_error)
        return cls(rho=b.rho(qdd_max), alpha=b.alpha, mass_model=b.mass_model,
                   mass_scale=b.mass_scale, **others)

    @classmethod
    def design(cls, model, context) -> "RobustInverseDynamicsGains":
        """`from_uncertainty` with Q_M = max_t ||a_d||, the friction error at the sampled |v|;
        eps >= (1 + alpha) rho ||P22|| dt."""
        unc, (_, _, a_d), n = context.uncertainty, context.samples, model.n
        g = cls.from_uncertainty(model, float(np.max(np.linalg.norm(a_d, axis=1))),
                                 unc.payload_mass, unc.payload_com, unc.inertia_scale,
                                 velocity_limit=context.velocity_range, period=context.dt,
                                 friction_error=friction_error(unc, context),
                                 **cls.design_fields(model, context))
        p22 = np.linalg.norm(robust_lyapunov_matrix(g.vector("kp", n), g.vector("kv", n))[n:, n:],
                             2)
        return g.replace(eps=max(g.eps, (1.0 + g.alpha) * g.rho * p22 * context.dt))


def friction_error(uncertainty, context) -> float:
    """sup ||tau_f - tau_f^|| <= ||db |v|_max + dfc|| [N m] over the sampled velocity range."""
    viscous, coulomb = uncertainty.friction_bounds(context.model.n)
    return float(np.linalg.norm(viscous * context.velocity_range + coulomb))


@register
class RobustInverseDynamics(ControlLaw):
    """tau = M^ y + C^ v + g^ + tau_f^(v), y = a_d + Kv ed + Kp e + dy (docs/math.md section 2):
    M^ = M^(q)
    (nominal) or c I (scaled_identity); rho = rho_0 + alpha/(1 - alpha) ||Kv ed + Kp e||;
    w = B^T P zeta; dy discretizes rho w/||w|| (`boundary_layer`: sat(w), or `implicit`:
    backward Euler). V = zeta^T P zeta."""

    name = "robust_inverse_dynamics"
    Gains = RobustInverseDynamicsGains
    default_qp_weighting = "mass_inverse"  # measured best of the QPs (docs/math.md 7)
    STATE = ("_zeta", "_q", "_dy", "_w_norm", "_rho", "_inside")

    def _configure(self) -> None:
        n, g = self.n, self.gains
        self.kp = g.vector("kp", n)
        self.kv = g.vector("kv", n)
        self.P = robust_lyapunov_matrix(self.kp, self.kv)
        self._BtP = self.P[n:]  # B^T P: the lower block row
        A, _ = error_dynamics(self.kp, self.kv)
        self._BtP_pred = self._BtP @ (np.eye(2 * n) + g.period * A)
        self._P22 = self.P[n:, n:]
        self._scaled = g.mass_model == "scaled_identity"
        self._implicit = g.robust_term == "implicit"
        G = g.period * self._P22  # nominal M^: M^-1 M^ = I
        self._G_eig = np.linalg.eigh(0.5 * (G + G.T))
        self._alpha_gain = g.alpha / (1.0 - g.alpha)

    def reset(self) -> None:
        self._zeta = np.zeros(2 * self.n)
        self._q = np.zeros(self.n)
        self._dy = np.zeros(self.n)
        self._w_norm, self._rho, self._inside = 0.0, self.gains.rho, True

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        e, ed = q_d - q, v_d - v
        self._zeta[:self.n], self._zeta[self.n:] = e, ed
        self._q[:] = q
        feedback = self.kv * ed + self.kp * e
        w = self._BtP @ self._zeta
        self._w_norm = float(np.linalg.norm(w))
        self._rho = self.gains.rho + self._alpha_gain * float(np.linalg.norm(feedback))
        if self._implicit and not self._scaled:
            s2, V = self._G_eig
            self._dy, self._inside = implicit_sign(self._BtP_pred @ self._zeta, s2, V,
                                                   self._rho)
        elif self._implicit:
            self._dy, self._inside = self._scaled_implicit(q, ed, a_d + feedback, w)
        else:
            self._dy, self._inside = boundary_layer(w, self._rho, self.gains.eps)
        y = a_d + feedback + self._dy
        if self._scaled:
            tau = self.gains.mass_scale * y + self.model.inverse_dynamics(q, v, 0.0 * v)
        else:
            tau = self.model.inverse_dynamics(q, v, y)
        return self._friction_torque(tau, v)

    def _scaled_implicit(self, q, ed, y_0, w):
        """The implicit step for M^ = c I, predicted with the nominal M (docs/math.md 2)."""
        dt, c, n = self.gains.period, self.gains.mass_scale, self.n
        M_inv = np.linalg.inv(self.model.mass_matrix(q))
        a_d = y_0 - self.kv * ed - self.kp * (self._zeta[:n])
        w_pred = w + dt * (self.P[n:, :n] @ ed + self._P22 @ (a_d - c * (M_inv @ y_0)))
        S = self._P22 @ M_inv
        s2, V = np.linalg.eigh((0.5 * dt * c) * (S + S.T))
        s2 = np.maximum(s2, 1e-9 * s2[-1])  # sym(P22 M^-1) is PD for uniform P22
        return implicit_sign(w_pred, s2, V, self._rho)

    def lyapunov(self) -> float:
        return float(self._zeta @ self.P @ self._zeta)

    def lyapunov_torque_gradient(self) -> np.ndarray:
        """g = -2 M^-1 B^T P zeta, M nominal (docs/math.md section 7)."""
        return -2.0 * np.linalg.solve(self.model.mass_matrix(self._q), self._BtP @ self._zeta)

    def describe(self) -> dict:
        g = self.gains
        mass = "M^(q) nominal" if not self._scaled else f"{g.mass_scale:.4g} I"
        return {"M^": mass, "alpha": f"{g.alpha:.4g}", "robust term": g.robust_term}

    def state(self) -> dict:
        return {"V": self.lyapunov(), "dy_norm": float(np.linalg.norm(self._dy)),
                "BtPzeta_norm": self._w_norm, "rho": self._rho,
                "in_boundary_layer": float(self._inside)}
