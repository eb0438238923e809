"""Torque optimisation after any law (MATH.md section 7):

    min 1/2 (tau - tau_0)^T Pi (tau - tau_0)   s.t.   tau_min <= tau <= tau_max  (N tau <= c).

Pi is the identity, a constant diagonal, or M(q)^-1 (Gauss: least change of acceleration in
the kinetic-energy metric). Solvers: "primal" (OSQP, set up once, updated and warm started
each step) and "dual": min_{lambda >= 0} 1/2 lambda^T N W N^T lambda + lambda^T (c - N tau_0),
W = Pi^-1, tau = tau_0 - W N^T lambda, by Hildreth coordinate descent with an exact step on
the active face (solve W_AA mu = tau_0,A - bound_A) that ends it once the KKT conditions hold.
A tau_0 inside the limits is returned unchanged (lambda = 0 is optimal). Where a solver does
not converge the result is the clipped tau_0, counted in `fallbacks`.
"""

from __future__ import annotations

import numpy as np
import osqp
import pinocchio as pin
import scipy.sparse as sp

from .errors import TorqueControlError

WEIGHTINGS = ("identity", "diagonal", "mass_inverse")
_OSQP_MAX_ITER = 10000
SOLVERS = ("primal", "dual")


class TorqueQP:
    """`solve(q, tau_0) -> tau`; `active_limits` (last solve), `steps_with_active_limits`,
    `fallbacks`, `steps` are counters. `tol`: solver tolerance (OSQP eps, dual multiplier
    sign); `max_iter`: Hildreth sweeps of the dual. `weights`: the diagonal of Pi for
    weighting="diagonal". Limits default to the model's effort limits."""

    def __init__(self, model, weighting: str = "mass_inverse", solver: str = "dual",
                 tau_min=None, tau_max=None, weights=None, tol: float = 1e-10,
                 max_iter: int = 200):
        if weighting not in WEIGHTINGS:
            raise TorqueControlError(f"unknown weighting {weighting!r}; use "
                                     f"{', '.join(WEIGHTINGS)}")
        if solver not in SOLVERS:
            raise TorqueControlError(f"unknown solver {solver!r}; use {', '.join(SOLVERS)}")
        n = model.n
        self.model, self.n, self.weighting, self.solver = model, n, weighting, solver
        effort = model.limits.effort
        self._set_bounds(-effort if tau_min is None else tau_min,
                         effort if tau_max is None else tau_max)
        self.weights = np.ones(n) if weights is None else _vector(weights, n)
        if np.any(self.weights <= 0.0):
            raise TorqueControlError("weights: the diagonal of Pi must be > 0")
        self.tol, self.max_iter = tol, max_iter
        self._lam = np.zeros(2 * n)  # [upper_1, lower_1, ..., upper_n, lower_n], warm start
        triu = np.triu_indices(n)
        order = np.lexsort((triu[0], triu[1]))  # CSC order: by column, then row
        self._csc = (triu[0][order], triu[1][order])
        self._lower = np.tril_indices(n, -1)
        if solver == "primal":
            self._setup_osqp()
        self.reset()

    def _set_bounds(self, tau_min, tau_max) -> None:
        self.tau_min, self.tau_max = _vector(tau_min, self.n), _vector(tau_max, self.n)
        if np.any(self.tau_min >= self.tau_max):
            raise TorqueControlError("tau_min must be < tau_max for every joint")
        self._limit_tol = 1e-7 * (1.0 + float(np.max(self.tau_max - self.tau_min)))  # [N m]

    def set_limits(self, tau_min, tau_max) -> None:
        """New torque limits (scalars or per joint) for the following solves."""
        self._set_bounds(tau_min, tau_max)
        if self.solver == "primal":
            self._osqp.update(l=self.tau_min, u=self.tau_max)

    def reset(self) -> None:
        self.active_limits = 0
        self.steps = self.steps_with_active_limits = self.fallbacks = 0
        self._lam[:] = 0.0

    # --- weighting ---------------------------------------------------------------------
    def inverse_weight(self, q: np.ndarray) -> np.ndarray:
        """W = Pi^-1 (for mass_inverse simply M(q))."""
        if self.weighting == "mass_inverse":
            return self._symmetric(pin.crba(self.model.model, self.model.data, q))
        return np.diag(1.0 / self.weights) if self.weighting == "diagonal" else np.eye(self.n)

    def weight(self, q: np.ndarray) -> np.ndarray:
        """Pi."""
        if self.weighting == "mass_inverse":
            m = self.model
            return self._symmetric(pin.computeMinverse(m.model, m.data, q))
        return np.diag(self.weights) if self.weighting == "diagonal" else np.eye(self.n)

    def _symmetric(self, upper: np.ndarray) -> np.ndarray:
        # pinocchio fills the upper triangle only; index copy is cheaper than np.triu.
        full = np.array(upper)
        full[self._lower] = full.T[self._lower]
        return full

    # --- the stage ---------------------------------------------------------------------
    def solve(self, q: np.ndarray, tau_0: np.ndarray) -> np.ndarray:
        self.steps += 1
        if np.all(tau_0 <= self.tau_max) and np.all(tau_0 >= self.tau_min):
            self.active_limits = 0
            self._lam[:] = 0.0
            return np.array(tau_0, dtype=float)
        tau = self._primal(q, tau_0) if self.solver == "primal" else self._dual(q, tau_0)
        if tau is None:
            self.fallbacks += 1
            tau = tau_0
        tau = np.clip(tau, self.tau_min, self.tau_max)  # removes the solvers' tolerance
        at_limit = (tau >= self.tau_max - self._limit_tol) | (tau <= self.tau_min + self._limit_tol)
        self.active_limits = int(np.count_nonzero(at_limit))
        self.steps_with_active_limits += self.active_limits > 0
        return tau

    # --- primal: OSQP ------------------------------------------------------------------
    def _setup_osqp(self) -> None:
        Pi = self.weight(self.model.neutral())
        P = sp.csc_matrix((Pi[self._csc], self._csc), shape=(self.n, self.n))
        self._osqp = osqp.OSQP()
        self._osqp.setup(P, np.zeros(self.n), sp.identity(self.n, format="csc"), self.tau_min,
                         self.tau_max, verbose=False, polishing=True, warm_starting=True,
                         eps_abs=self.tol, eps_rel=self.tol, max_iter=_OSQP_MAX_ITER,
                         polish_refine_iter=5, scaling=0)  # scaling: polish fails on M^-1

    def _primal(self, q, tau_0):
        Pi = self.weight(q)
        if self.weighting == "mass_inverse":
            self._osqp.update(Px=Pi[self._csc], q=-Pi @ tau_0)
        else:
            self._osqp.update(q=-Pi @ tau_0)
        result = self._osqp.solve(raise_error=False)  # a failure is a counted fallback
        return result.x if result.info.status_val == osqp.SolverStatus.OSQP_SOLVED else None

    # --- dual: Hildreth with an exact step on the active face --------------------------
    def _dual(self, q, tau_0):
        W = self.inverse_weight(q)
        lam = self._lam
        if self._face_step(W, tau_0, lam[0::2] > 0.0, lam[1::2] > 0.0) or self._face_step(
                W, tau_0, tau_0 > self.tau_max, tau_0 < self.tau_min):
            return self._tau
        tau = tau_0 - W @ (lam[0::2] - lam[1::2])
        diag = np.diag(W)
        for _ in range(self.max_iter):
            for j in range(self.n):
                for k, sign, bound in ((2 * j, 1.0, self.tau_max[j]),
                                       (2 * j + 1, -1.0, -self.tau_min[j])):
                    slack = bound - sign * tau[j]
                    new = max(0.0, lam[k] - slack / diag[j])
                    if new != lam[k]:
                        tau -= (sign * (new - lam[k])) * W[:, j]
                        lam[k] = new
            if self._face_step(W, tau_0, lam[0::2] > 0.0, lam[1::2] > 0.0):
                return self._tau
        lam[:] = 0.0
        return None

    def _face_step(self, W, tau_0, upper, lower) -> bool:
        """Solve the equality problem on the active joints; True (lambda, tau set) if KKT."""
        J = np.flatnonzero(upper | lower)
        if len(J) == 0 or (upper & lower).any():
            return False
        up = upper[J]
        bound = np.where(up, self.tau_max[J], self.tau_min[J])
        mu = np.linalg.solve(W[J][:, J], tau_0[J] - bound)  # mu = lambda_up - lambda_low
        if np.where(up, mu, -mu).min() < -self.tol:
            return False
        tau = tau_0 - W[:, J] @ mu
        tau[J] = bound  # exactly on the face (no roundoff): identity weighting is clipping
        if max((tau - self.tau_max).max(), (self.tau_min - tau).max()) > self._limit_tol:
            return False
        self._lam[:] = 0.0
        self._lam[2 * J] = np.maximum(mu, 0.0)
        self._lam[2 * J + 1] = np.maximum(-mu, 0.0)
        self._tau = tau
        return True


def _vector(value, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
