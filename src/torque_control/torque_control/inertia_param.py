"""Log-Cholesky coordinates theta of bodies' inertial parameters, J(pi_b) = L L^T (docs/math.md
section 9); arrays (bodies, 10), theta kept as factors L (bodies, 4, 4)."""

from __future__ import annotations

import numpy as np

_ROWS, _COLS = np.tril_indices(4)  # theta: L's lower triangle, row by row
_DIAG_FLAT = np.array([0, 5, 10, 15])  # L's diagonal in its flattened (16,) form
_HALF_LOWER = np.tril(np.ones((4, 4))) - 0.5 * np.eye(4)
_MAX_LOG_GROWTH = 30.0  # per step, of a diagonal entry of L (e^30: far beyond any real step)


def _linear_maps() -> tuple[np.ndarray, np.ndarray]:
    """(10, 16) pi_b -> J flattened and (16, 10) back (one matmul each, not a dozen calls)."""
    to_j = np.zeros((10, 16))
    index = {(0, 0): 4, (0, 1): 5, (1, 1): 6, (0, 2): 7, (1, 2): 8, (2, 2): 9}
    inertia = np.zeros((10, 3, 3))  # I as a linear function of pi_b
    for (i, j), k in index.items():
        inertia[k, i, j] = inertia[k, j, i] = 1.0
    sigma = 0.5 * np.trace(inertia, axis1=1, axis2=2)[:, None, None] * np.eye(3) - inertia
    J = np.zeros((10, 4, 4))
    J[:, :3, :3] = sigma
    for axis in range(3):
        J[1 + axis, axis, 3] = J[1 + axis, 3, axis] = 1.0
    J[0, 3, 3] = 1.0
    to_j[:] = J.reshape(10, 16)
    # exact on symmetric J (to_j has full row rank); its entries are multiples of 1/2
    from_j = np.round(2.0 * np.linalg.pinv(to_j)) / 2.0
    return to_j, from_j


_TO_J, _FROM_J = _linear_maps()
_MASS_FIRST = np.array([3, 0, 1, 2])
_TO_J_MASS_FIRST = _TO_J.reshape(10, 4, 4)[:, _MASS_FIRST][:, :, _MASS_FIRST].reshape(10, 16)


def pseudo_inertia(bodies: np.ndarray) -> np.ndarray:
    """J (bodies, 4, 4) of parameters (bodies, 10); linear in them."""
    return (bodies @ _TO_J).reshape(-1, 4, 4)


def mass_first(bodies: np.ndarray) -> np.ndarray:
    """[[m, h^T], [h, Sigma]] (bodies, 4, 4): J reordered; its Cholesky pivots on m, then
    Sigma_c."""
    return (bodies @ _TO_J_MASS_FIRST).reshape(-1, 4, 4)


def parameters(J: np.ndarray) -> np.ndarray:
    """(bodies, 10) of symmetric J (bodies, 4, 4): the inverse of `pseudo_inertia`."""
    return J.reshape(-1, 16) @ _FROM_J


def factor(bodies: np.ndarray) -> np.ndarray:
    """L (bodies, 4, 4), J = L L^T; raises np.linalg.LinAlgError for an inconsistent body."""
    return np.linalg.cholesky(pseudo_inertia(bodies))


def theta_of_factor(L: np.ndarray) -> np.ndarray:
    """theta (bodies, 10): L's lower triangle row by row, log on the diagonal."""
    theta = L[:, _ROWS, _COLS].copy()
    diag = _ROWS == _COLS
    theta[:, diag] = np.log(theta[:, diag])
    return theta


def factor_of_theta(theta: np.ndarray) -> np.ndarray:
    L = np.zeros((len(theta), 4, 4))
    L[:, _ROWS, _COLS] = theta
    flat = L.reshape(-1, 16)
    flat[:, _DIAG_FLAT] = np.exp(flat[:, _DIAG_FLAT])
    return L


def parameters_of_theta(theta: np.ndarray) -> np.ndarray:
    """pi(theta) (bodies, 10): consistent for every theta."""
    L = factor_of_theta(theta)
    return parameters(L @ np.swapaxes(L, 1, 2))


def step(L: np.ndarray, L_inv: np.ndarray, d_pi: np.ndarray,
         floor: np.ndarray | None = None) -> np.ndarray:
    """The factor after theta += (d pi / d theta)^-1 d_pi (d_pi = dt pi_dot, (bodies, 10)):
    L + L Phi(X), X = L^-1 J(d_pi) L^-T, log-diagonal clamped at `floor` (bodies, 4). J stays
    positive definite; pi + d_pi + O(|d_pi|^2) (docs/math.md section 9)."""
    phi = L_inv @ pseudo_inertia(d_pi) @ np.swapaxes(L_inv, 1, 2)
    phi *= _HALF_LOWER
    new = L @ phi
    new += L
    log_growth = phi.reshape(-1, 16)[:, _DIAG_FLAT]
    np.minimum(log_growth, _MAX_LOG_GROWTH, out=log_growth)  # an absurd step stays finite
    diagonal = L.reshape(-1, 16)[:, _DIAG_FLAT] * np.exp(log_growth)
    if floor is not None:
        np.maximum(diagonal, floor, out=diagonal)
    new.reshape(-1, 16)[:, _DIAG_FLAT] = diagonal
    return new


def diagonal(L: np.ndarray) -> np.ndarray:
    """(bodies, 4): the diagonal of the factors L (bodies, 4, 4)."""
    return L.reshape(-1, 16)[:, _DIAG_FLAT].copy()


def jacobian(theta: np.ndarray) -> np.ndarray:
    """d pi / d theta (bodies, 10, 10), for checks (the laws never form it)."""
    L = factor_of_theta(theta)
    out = np.empty((len(theta), 10, 10))
    for k, (i, j) in enumerate(zip(_ROWS, _COLS)):
        dL = np.zeros_like(L)
        dL[:, i, j] = L[:, i, j] if i == j else 1.0
        dJ = dL @ np.swapaxes(L, 1, 2)
        out[:, :, k] = parameters(dJ + np.swapaxes(dJ, 1, 2))
    return out
