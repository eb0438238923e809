"""Uncertainty bounds the robust and adaptive laws need, computed instead of guessed.

The joint space is sampled (positions within the limits, velocities within the velocity
limits or a given operating range, fixed seed) and the nominal model is compared with the
"truth" models of the stated uncertainty: a payload point mass in [0, m_max] at the flange
and each link's inertia scaled within a range (`RobotModel.with_payload/with_inertia_scale`).
The bounds hold for the sampled set and the corner models; they are estimates, not proofs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import GainError
from .model import RobotModel

# pinocchio dynamic parameters per body: m, m c (3), Ixx, Ixy, Iyy, Ixz, Iyz, Izz.
_MASS, _FIRST_MOMENT, _INERTIA_DIAG, _INERTIA_OFF = [0], [1, 2, 3], [4, 6, 9], [5, 7, 8]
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
    """The corner truth models of the box payload_mass x inertia_scale (pi is affine in both,
    so the corners carry the extremes of every parameter)."""
    models = []
    for scale in sorted(set(inertia_scale)):
        scaled = nominal if scale == 1.0 else nominal.with_inertia_scale(scale)
        for mass in sorted(set(payload_mass)):
            models.append(scaled.with_payload(mass, payload_com) if mass > 0.0 else scaled)
    return models


@dataclass(frozen=True)
class InverseDynamicsBounds:
    """The constants of the robust inverse dynamics bound (docs/math.md section 2)."""

    alpha: float  # sup ||M^-1 M^ - I|| (spectral norm)
    M_M: float  # sup of the largest eigenvalue of M^-1 (i.e. sup ||M^-1||)
    M_m: float  # inf of the smallest eigenvalue of M^-1
    Phi: float  # sup ||C~ v + g~||, tilde = nominal - truth

    def rho(self, Q_M: float) -> float:
        """Constant part of rho: (alpha Q_M + M_M Phi) / (1 - alpha)."""
        return (self.alpha * Q_M + self.M_M * self.Phi) / (1.0 - self.alpha)


def inverse_dynamics_bounds(nominal: RobotModel, truths: list[RobotModel], samples: int = 500,
                            seed: int = 0, velocity_limit=None) -> InverseDynamicsBounds:
    """Sample alpha, M_M, M_m, Phi over the joint space and the truth models.

    Raises GainError when alpha >= 1: then no rho makes the robust design work.
    """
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
    if alpha >= 1.0:
        raise GainError(f"alpha: the model uncertainty gives ||M^-1 M^ - I|| = {alpha:.3g} >= 1;"
                        f" the robust inverse dynamics bound needs alpha < 1 (reduce the range)")
    return InverseDynamicsBounds(float(alpha), float(M_M), float(M_m), float(Phi))


def parameter_box(pi_0: np.ndarray, relative_range: float, payload_mass_max: float,
                  payload_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) per parameter containing every model of the stated uncertainty.

    Each body's parameters scale by a factor in [1 - f, 1 + f] (f = relative_range); the last
    body also carries a point mass in [0, payload_mass_max] at most payload_radius from its
    joint frame: it adds m_p to the mass, m_p c (|c| <= r) to the first moment, [0, m_p r^2]
    to a diagonal and [-m_p r^2 / 2, m_p r^2 / 2] to an off-diagonal inertia entry.
    Masses stay >= (1 - f) m_0 > 0 for f < 1.
    """
    lower = np.minimum((1.0 - relative_range) * pi_0, (1.0 + relative_range) * pi_0)
    upper = np.maximum((1.0 - relative_range) * pi_0, (1.0 + relative_range) * pi_0)
    last = len(pi_0) - PARAMETERS_PER_BODY
    m, r2 = payload_mass_max, payload_radius ** 2
    upper[last + np.array(_MASS)] += m
    lower[last + np.array(_FIRST_MOMENT)] -= m * payload_radius
    upper[last + np.array(_FIRST_MOMENT)] += m * payload_radius
    upper[last + np.array(_INERTIA_DIAG)] += m * r2
    lower[last + np.array(_INERTIA_OFF)] -= 0.5 * m * r2
    upper[last + np.array(_INERTIA_OFF)] += 0.5 * m * r2
    return lower, upper


def parameter_error_bound(pi_0: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """rho >= ||pi - pi_0|| for every pi in the box (its farthest corner)."""
    return float(np.linalg.norm(np.maximum(np.abs(lower - pi_0), np.abs(upper - pi_0))))


def reference_inertia(model: RobotModel, samples: int = 500, seed: int = 0) -> np.ndarray:
    """Per joint, the geometric mean of the smallest and largest M_ii over the joint space.

    Scales torque-level gains (Kp = m_ref w^2) so that the loop rate Kv / M_ii stays within
    a factor sqrt(max/min) of 2 zeta w at every configuration.
    """
    qs, _ = sample_joint_space(model, samples, seed)
    diag = np.array([np.diag(model.mass_matrix(q)) for q in qs])
    return np.sqrt(diag.min(axis=0) * diag.max(axis=0))
