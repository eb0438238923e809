"""Uncertainty bounds of the robust and adaptive laws, sampled (fixed seed) against the corner
models of the stated uncertainty: estimates, not proofs (docs/math.md sections 2 and 5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import GainError
from .model import RobotModel

# pinocchio dynamic parameters per body: m, m c (3), Ixx, Ixy, Iyy, Ixz, Iyz, Izz.
MASS, FIRST_MOMENT, INERTIA_DIAG, INERTIA_OFF = [0], [1, 2, 3], [4, 6, 9], [5, 7, 8]
PARAMETERS_PER_BODY = 10


def sample_joint_space(model: RobotModel, samples: int, seed: int = 0,
                       velocity_limit=None) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) arrays of shape (samples, n): q uniform in the limits, |v| <= velocity_limit."""
    rng = np.random.default_rng(seed)
    v_max = model.limits.velocity if velocity_limit is None else np.broadcast_to(
        np.asarray(velocity_limit, dtype=float), (model.n,))
    q = rng.uniform(model.limits.lower, model.limits.upper, (samples, model.n))
    v = rng.uniform(-1.0, 1.0, (samples, model.n)) * v_max
    return q, v


def uncertainty_models(nominal: RobotModel, payload_mass=(0.0, 0.0), payload_com=(0, 0, 0),
                       inertia_scale=(1.0, 1.0)) -> list[RobotModel]:
    """The corner truth models of the box payload_mass x inertia_scale."""
    models = []
    for scale in sorted(set(inertia_scale)):
        scaled = nominal if scale == 1.0 else nominal.with_inertia_scale(scale)
        for mass in sorted(set(payload_mass)):
            models.append(scaled.with_payload(mass, payload_com) if mass > 0.0 else scaled)
    return models


MASS_MODELS = ("nominal", "scaled_identity")


@dataclass(frozen=True)
class InverseDynamicsBounds:
    """alpha, M_M, M_m, Phi of docs/math.md section 2 for the chosen M^: `mass_model` "nominal"
    (M^(q)) or "scaled_identity" (mass_scale I, mass_scale = 2/(M_M + M_m))."""

    alpha: float  # sup ||M^-1 M^ - I|| (spectral norm) for the chosen M^
    M_M: float  # sup of the largest eigenvalue of M^-1 (i.e. sup ||M^-1||)
    M_m: float  # inf of the smallest eigenvalue of M^-1
    Phi: float  # sup ||C~ v + g~||, tilde = nominal - truth
    mass_model: str = "nominal"
    mass_scale: float = 1.0  # [kg m^2] of M^ = mass_scale I (scaled_identity only)
    alpha_nominal: float = 0.0  # sup ||M^-1 M^ - I|| with the nominal M^(q)

    def rho(self, Q_M: float) -> float:
        """Constant part of rho: (alpha Q_M + M_M Phi) / (1 - alpha)."""
        return (self.alpha * Q_M + self.M_M * self.Phi) / (1.0 - self.alpha)

    def describe(self) -> str:
        what = ("M^ = M^(q), the nominal model" if self.mass_model == "nominal" else
                f"M^ = {self.mass_scale:.4g} I = 2/(M_M + M_m) I (the nominal M^ gives "
                f"alpha = {self.alpha_nominal:.3g} >= 1)")
        return f"{what}; alpha = {self.alpha:.4g}"


def inverse_dynamics_bounds(nominal: RobotModel, truths: list[RobotModel], samples: int = 500,
                            seed: int = 0, velocity_limit=None) -> InverseDynamicsBounds:
    """Sample alpha, M_M, M_m, Phi and pick M^: the nominal if alpha < 1, else 2/(M_M + M_m) I
    (docs/math.md section 2). Raises GainError when no M^ gives alpha < 1."""
    qs, vs = sample_joint_space(nominal, samples, seed, velocity_limit)
    eye = np.eye(nominal.n)
    alpha = M_M = Phi = 0.0
    M_m = np.inf
    for q, v in zip(qs, vs):
        M_hat = nominal.mass_matrix(q)
        h_hat = nominal.inverse_dynamics(q, v, np.zeros(nominal.n))  # C^ v + g^
        for truth in truths:
            M_inv = np.linalg.inv(truth.mass_matrix(q))
            eig = np.linalg.eigvalsh(0.5 * (M_inv + M_inv.T))
            alpha = max(alpha, np.linalg.norm(M_inv @ M_hat - eye, 2))
            M_M, M_m = max(M_M, eig[-1]), min(M_m, eig[0])
            Phi = max(Phi, np.linalg.norm(h_hat - truth.inverse_dynamics(q, v, 0.0 * v)))
    if alpha < 1.0:
        return InverseDynamicsBounds(float(alpha), float(M_M), float(M_m), float(Phi),
                                     alpha_nominal=float(alpha))
    scaled = (M_M - M_m) / (M_M + M_m)
    if not (M_m > 0.0 and scaled < 1.0 - 1e-12):
        raise GainError(f"alpha: no M^ gives ||M^-1 M^ - I|| < 1: the nominal M^ gives "
                        f"{alpha:.3g} and M^-1 is not bounded away from 0 (smallest "
                        f"eigenvalue {M_m:.3g}); the robust inverse dynamics bound needs alpha"
                        f" < 1 (reduce the range)")
    return InverseDynamicsBounds(float(scaled), float(M_M), float(M_m), float(Phi),
                                 "scaled_identity", float(2.0 / (M_M + M_m)), float(alpha))


def parameter_box(pi_0: np.ndarray, relative_range: float, payload_mass_max: float,
                  payload_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) per parameter containing every model of the stated uncertainty: each body
    scaled in [1 - f, 1 + f], f = relative_range, plus a payload point mass in
    [0, payload_mass_max] within payload_radius of the last body (docs/math.md section 5)."""
    lower = np.minimum((1.0 - relative_range) * pi_0, (1.0 + relative_range) * pi_0)
    upper = np.maximum((1.0 - relative_range) * pi_0, (1.0 + relative_range) * pi_0)
    last = len(pi_0) - PARAMETERS_PER_BODY
    m, r2 = payload_mass_max, payload_radius ** 2
    upper[last + np.array(MASS)] += m
    lower[last + np.array(FIRST_MOMENT)] -= m * payload_radius
    upper[last + np.array(FIRST_MOMENT)] += m * payload_radius
    upper[last + np.array(INERTIA_DIAG)] += m * r2
    lower[last + np.array(INERTIA_OFF)] -= 0.5 * m * r2
    upper[last + np.array(INERTIA_OFF)] += 0.5 * m * r2
    return lower, upper


def parameter_error_bound(pi_0: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """rho >= ||pi - pi_0|| for every pi in the box (its farthest corner)."""
    return float(np.linalg.norm(np.maximum(np.abs(lower - pi_0), np.abs(upper - pi_0))))


def reference_inertia(model: RobotModel, samples: int = 500, seed: int = 0) -> np.ndarray:
    """Per joint, the geometric mean of the smallest and largest M_ii over the joint space
    (docs/math.md section 11)."""
    qs, _ = sample_joint_space(model, samples, seed)
    diag = np.array([np.diag(model.mass_matrix(q)) for q in qs])
    return np.sqrt(diag.min(axis=0) * diag.max(axis=0))
