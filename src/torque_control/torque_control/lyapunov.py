"""Lyapunov pieces shared by the laws (docs/math.md, Conventions): A, B, P, boundary layer.

zeta = [e; ed], A = [[0, I], [-Kp, -Kv]], B = [[0], [I]], A^T P + P A = -Q (Q = I).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .errors import GainError


def error_dynamics(kp: np.ndarray, kv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of zeta_dot = A zeta + B u for diagonal gains given as (n,) vectors."""
    n = len(kp)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(kp), -np.diag(kv)]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    return A, B


def lyapunov_matrix(kp: np.ndarray, kv: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
    """P > 0 with A^T P + P A = -Q (default Q = I_2n)."""
    A, _ = error_dynamics(kp, kv)
    Q = np.eye(len(A)) if Q is None else Q
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)
    P = 0.5 * (P + P.T)
    if np.linalg.eigvalsh(P)[0] <= 0.0:
        raise GainError("kp: A is not Hurwitz for these Kp, Kv (no P > 0 solves A^T P + P A = -Q)")
    return P


def boundary_layer(w: np.ndarray, rho: float, eps: float) -> tuple[np.ndarray, bool]:
    """(rho w/||w|| if ||w|| > eps else (rho/eps) w, inside): continuous at ||w|| = eps."""
    norm = float(np.linalg.norm(w))
    if norm > eps:
        return (rho / norm) * w, False
    return (rho / eps) * w, True
