"""Adaptive inverse dynamics with the composite update (docs/math.md section 3)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .. import bounds
from ..errors import ModelError
from ..gains import AccelerationPDGains, gain_field
from ..lyapunov import lyapunov_matrix
from . import register
from ._adaptation_gains import (AdaptationGains, per_mean_square, mean_excitation,
                                scale_vector)
from ._adaptive import ParameterEstimate, WithParameterEstimate
from ._friction_estimate import FrictionEstimate
from ._prediction_error import PredictionError
from .base import ControlLaw


@dataclass(frozen=True)
class AdaptiveInverseDynamicsGains(AdaptationGains, AccelerationPDGains):
    # Gamma, the box, prediction_rate and prediction_normalization are designed per body
    # (`AdaptationGains.design_fields`, `adaptation_rate`); the class values are placeholders.
    accel_cutoff: float = gain_field(100.0, "cutoff of the low-pass on the differentiated v"
                                     " (the measured a) [rad/s]", per_joint=False)
    max_condition: float = gain_field(1e6, "M^ is used only if positive definite with"
                                      " condition number below this (else the nominal M)",
                                      lower=1.0, per_joint=False)

    @classmethod
    def friction_rate(cls, model, samples, pd_fields: dict, w_a: float,
                      column: np.ndarray) -> np.ndarray:
        """Gamma_f^-1 per joint: ed_dot = m_j^-1 y_j theta~_j, theta~_dot = Gamma_f^-1 y_j m_j^-1
        P22_jj ed_j has its mode at w_a for Gamma_f^-1 = w_a^2 m_ref^2 / (P22_jj E[y^2])
        (docs/math.md section 17)."""
        kp = np.broadcast_to(np.asarray(pd_fields["kp"], float), (model.n,))
        kv = np.broadcast_to(np.asarray(pd_fields["kv"], float), (model.n,))
        p22 = np.diag(lyapunov_matrix(kp, kv)[model.n:, model.n:])
        return per_mean_square(w_a ** 2 * bounds.reference_inertia(model) ** 2 / p22, column)

    @classmethod
    def adaptation_rate(cls, model, scale: dict, samples, pd_fields: dict, w_a: float) -> float:
        """gamma of Gamma^-1 = gamma S^2: the tracking term's fastest mode at w_a [rad/s]
        (docs/math.md section 3)."""
        K = mean_excitation(model, scale_vector(scale), samples, through_mass=True)
        kp = np.asarray(pd_fields["kp"], float)
        kv = np.asarray(pd_fields["kv"], float)
        p22 = np.diag(lyapunov_matrix(kp, kv)[model.n:, model.n:])
        lam = np.linalg.eigvalsh(np.sqrt(np.outer(p22, p22)) * K)[-1]
        return float(w_a ** 2 / lam)


@register
class AdaptiveInverseDynamics(WithParameterEstimate, ControlLaw):
    """tau = M^(q) y + C^(q, v) v + g^(q) + Y_f(v) theta_f^, y = a_d + Kv ed + Kp e, hats from
    pi^; composite update (docs/math.md sections 3, 6, 9, 17):

        pi^_dot = Gamma^-1 Phi^T B^T P zeta
                  - beta Gamma^-1 Y_p^T eps_p / (nu + tr(Y_p Gamma^-1 Y_p^T)),
        theta_f^_dot = Gamma_f^-1 Y_f(v)^T M^^-1 B^T P zeta   (theta_f^ >= 0),

    Phi = M^^-1 Y(q, v, a), a the low-passed (accel_cutoff) differentiated v, eps_p = Y_p pi^ -
    tau_p (`PredictionError`); pi^ in the box, every body consistent; the nominal M where M^ is
    worse conditioned than max_condition. V = zeta^T P zeta + pi~^T Gamma pi~, pi~ = pi^ -
    reference_pi (default the nominal pi). Raises ModelError for a massless body."""

    name = "adaptive_inverse_dynamics"
    Gains = AdaptiveInverseDynamicsGains
    default_qp_weighting = "mass_inverse"  # measured best of the QPs (docs/math.md 7)
    STATE = ("reference_pi", "_zeta", "_a", "_v_prev", "_fallback", "_w_norm", "_Minv_w")
    STATE_PARTS = ("estimate", "prediction", "friction_estimate")

    def __init__(self, model, gains=None, friction=None):
        massless = [name for name, m in zip(model.joint_names, model.pi[0::10]) if not m > 0.0]
        if massless:  # no consistent estimate (m > 0) starts there, and M^(pi^) needs m > 0
            raise ModelError(
                f"adaptive_inverse_dynamics: the body moved by joint(s) {', '.join(massless)} "
                "is massless in the model (a link without <inertial>?); its estimate is kept "
                "physically consistent, which needs a mass > 0: give the link an <inertial> "
                "in the URDF, or use passivity_adaptive")
        self.estimate_model = model.copy()  # holds pi^, updated in place
        self.estimate = ParameterEstimate(model.pi)
        self.reference_pi = model.pi.copy()
        self.prediction = PredictionError(model)
        self.friction_estimate = FrictionEstimate(model.n)
        super().__init__(model, gains, friction)

    def _configure(self) -> None:
        self.kp = self.gains.vector("kp", self.n)
        self.kv = self.gains.vector("kv", self.n)
        self.P = lyapunov_matrix(self.kp, self.kv)
        self._BtP = self.P[self.n:]
        self.estimate.configure(self.gains, self.n)
        self.friction_estimate.configure(self.gains.friction_rate_viscous,
                                         self.gains.friction_rate_coulomb)

    def set_state(self, state) -> None:
        super().set_state(state)
        self.estimate_model.set_parameters(self.estimate.pi_hat)  # M^, C^, g^ of pi^

    def reset(self) -> None:
        self.estimate.reset()
        self.friction_estimate.reset()
        self._zeta = np.zeros(2 * self.n)
        self._a = np.zeros(self.n)
        self._v_prev = None
        self.prediction.reset()
        self._fallback, self._w_norm = False, 0.0
        self._Minv_w = np.zeros(self.n)  # M^^-1 B^T P zeta of the last compute

    def _measured_acceleration(self, v: np.ndarray, dt: float) -> np.ndarray:
        if dt > 0.0:
            k = dt * self.gains.accel_cutoff / (1.0 + dt * self.gains.accel_cutoff)
            self._a += k * ((v - self._v_prev) / dt - self._a)
        self._v_prev = v.copy()
        return self._a

    def _solve_guarded(self, q: np.ndarray, w: np.ndarray) -> np.ndarray:
        """M^-1 w with M^ (pinocchio's U D U^T), or the nominal M where M^ fails the guard."""
        est = self.estimate_model
        pin.crba(est.model, est.data, q)
        pin.cholesky.decompose(est.model, est.data)
        d = est.data.D.tolist()  # (Python min/max: a third of numpy's time on 7 entries)
        # max D_ii / min D_ii <= cond(M^) (D holds Schur complements): a cheap estimate.
        lo = min(d)
        self._fallback = not (lo > 0.0 and max(d) <= self.gains.max_condition * lo)
        if self._fallback:
            return np.linalg.solve(self.model.mass_matrix(q), w)
        return pin.cholesky.solve(est.model, est.data, w)

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        dt = self.estimate.advance(t)
        a = self._measured_acceleration(v, dt)
        est = self.estimate_model
        est.set_parameters(self.estimate.pi_hat)
        e, ed = q_d - q, v_d - v
        self._zeta[:self.n], self._zeta[self.n:] = e, ed
        w = self._BtP @ self._zeta
        self._w_norm = math.sqrt(float(w @ w))
        # Phi^T w = Y^T M^-1 w (M symmetric): one solve with a vector, not with Y.
        self._Minv_w = self._solve_guarded(q, w)
        Phi_T_w = self.model.regressor(q, v, a).T @ self._Minv_w
        self.estimate.set_rate(self.estimate.gamma_inv * Phi_T_w,
                               self.prediction.rate(q, v, dt, self.estimate, self.gains))
        y = a_d + self.kv * ed + self.kp * e
        if self._fallback:  # M y + C^ v + g^
            tau = self.model.mass_matrix(q) @ y + est.inverse_dynamics(q, v, np.zeros(self.n))
        else:  # M^ y + C^ v + g^: one RNEA on the estimate's model
            tau = est.inverse_dynamics(q, v, y)
        return self._with_friction(tau, q, v, self._Minv_w, dt)

    def lyapunov(self) -> float:
        return float(self._zeta @ self.P @ self._zeta) + self.estimate.lyapunov_term(
            self.reference_pi)

    def lyapunov_torque_gradient(self) -> np.ndarray:
        """g = -2 M^^-1 B^T P zeta with the update's M^ (or nominal M); no solve of its own."""
        return -2.0 * self._Minv_w

    def state(self) -> dict:
        return {"V": self.lyapunov(), "pi_hat": self.estimate.pi_hat.copy(),
                "BtPzeta_norm": self._w_norm, "prediction_error_norm": self.prediction.norm,
                "mass_fallback": float(self._fallback)}
