"""Lyapunov pieces shared by the laws (docs/math.md, Conventions): zeta = [e; ed],
A = [[0, I], [-Kp, -Kv]], B = [[0], [I]], A^T P + P A = -Q; boundary layer and implicit sign."""

from __future__ import annotations

import math

import numpy as np

from .errors import GainError


def error_dynamics(kp: np.ndarray, kv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of zeta_dot = A zeta + B u for diagonal gains given as (n,) vectors."""
    n = len(kp)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(kp), -np.diag(kv)]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    return A, B


def lyapunov_matrix(kp: np.ndarray, kv: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
    """P > 0 with A^T P + P A = -Q (default Q = I_2n)."""
    import scipy.linalg  # here: its import is a third of a replay's start (~0.3 s)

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


def implicit_sign(w_pred: np.ndarray, s2: np.ndarray, V: np.ndarray | None, rho: float,
                  iterations: int = 30) -> tuple[np.ndarray, bool]:
    """x = argmin_{||x|| <= rho} 1/2 x^T G x - w_pred^T x, the backward-Euler x in rho Sgn(w+),
    w+ = w_pred - G x (docs/math.md, Conventions). G = V diag(s2) V^T (None: the identity, w_pred
    and x in G's eigen-coordinates). Returns (x, on_surface)."""
    c = w_pred if V is None else V.T @ w_pred
    x = c / s2
    norm = math.sqrt(float(x @ x))  # (np.linalg.norm: several times the time here)
    if norm <= rho:
        return (x if V is None else V @ x), True
    if rho <= 0.0:
        return np.zeros(len(x) if V is None else V.shape[0]), False
    mu = 0.0
    for _ in range(iterations):
        d = s2 + mu
        x = c / d
        norm = math.sqrt(float(x @ x))
        phi = 1.0 / norm - 1.0 / rho
        if abs(phi) * rho < 1e-12:
            break
        dnorm = -float(np.sum(c * c / d ** 3)) / norm
        mu = max(0.0, mu + phi * norm ** 2 / dnorm)  # Newton: mu - phi / phi'
    x = x * (rho / norm)
    return (x if V is None else V @ x), False
