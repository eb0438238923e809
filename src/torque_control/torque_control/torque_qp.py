"""Torque optimisation after any law (docs/math.md section 7):

    min 1/2 (tau - tau_0)^T Pi (tau - tau_0)   s.t.   tau_min <= tau <= tau_max,

Pi = I, a diagonal, M(q)^-1 or `lyapunov`; solvers "primal" (OSQP) and "dual" (active set)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import TorqueControlError

METRICS = ("identity", "diagonal", "mass_inverse", "lyapunov")  # what TorqueQP solves
# The setting's choices: "default" is the law's own metric (`resolve_weighting`).
WEIGHTINGS = (*METRICS, "default")
LYAPUNOV_WEIGHT = 100.0  # k: the V_dot change against M^-1's (docs/math.md section 7)
_OSQP_MAX_ITER = 10000
SOLVERS = ("primal", "dual")
_HILDRETH_SWEEPS = 3  # the warm start of the dual's monotone active-set method
_STATE_METRICS = ("mass_inverse", "lyapunov")  # Pi depends on q (and g): solved iteratively


class TorqueQP:
    """`solve(q, tau_0) -> tau`; counters `active_limits`, `steps_with_active_limits`,
    `fallbacks`, `steps`. `tol`: solver tolerance; `max_iter`: the dual's budget; `weights`: Pi's
    diagonal ("diagonal"); `gradient`: the law's g = dV_dot/dtau [1/s] ("lyapunov"). Limits
    default to the model's effort limits [N m].

    Raises:
        TorqueControlError: unknown `weighting` (one of METRICS) or `solver`, lyapunov without
            `gradient`, `tau_min` not below `tau_max`, or a diagonal weight <= 0."""

    def __init__(self, model, weighting: str = "mass_inverse", solver: str = "dual",
                 tau_min=None, tau_max=None, weights=None, tol: float = 1e-10,
                 max_iter: int = 200, gradient=None):
        if weighting not in METRICS:
            raise TorqueControlError(f"unknown weighting {weighting!r}; use "
                                     f"{', '.join(METRICS)}" + (
                                         " (default: resolve_weighting with the law)"
                                         if weighting == "default" else ""))
        if weighting == "lyapunov" and gradient is None:
            raise TorqueControlError("weighting lyapunov: needs the law's gradient "
                                     "(gradient=law.lyapunov_torque_gradient)")
        self.gradient = gradient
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
        # tol: OSQP's eps and the dual's multiplier sign; max_iter: the dual's active-set steps
        # beyond each guess's first solve, and its Hildreth sweeps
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

    def get_state(self) -> dict:
        """Counters and the dual's warm start, copied (OSQP's own warm start is not in it)."""
        # OSQP keeps its iterates and adapted rho: after set_state the primal solves to its
        # tolerance from its last iterate, not bit for bit
        return {"active_limits": self.active_limits, "steps": self.steps,
                "steps_with_active_limits": self.steps_with_active_limits,
                "fallbacks": self.fallbacks, "_lam": self._lam.copy()}

    def set_state(self, state: dict) -> None:
        self.active_limits, self.steps = state["active_limits"], state["steps"]
        self.steps_with_active_limits = state["steps_with_active_limits"]
        self.fallbacks = state["fallbacks"]
        self._lam[:] = state["_lam"]

    # --- weighting ---------------------------------------------------------------------
    def inverse_weight(self, q: np.ndarray, g: np.ndarray | None = None) -> np.ndarray:
        """W = Pi^-1 (mass_inverse: M(q)); `g`: lyapunov's gradient (None: the law's now)."""
        if self.weighting in _STATE_METRICS:  # lyapunov: regularised by M^-1
            W = self._symmetric(pin.crba(self.model.model, self.model.data, q))
        elif self.weighting == "diagonal":
            W = np.diag(1.0 / self.weights)
        else:
            W = np.eye(self.n)
        rank_one = self._rank_one(W, g)
        if rank_one is not None:  # Sherman-Morrison of M^-1 + k g g^T / s
            h, s = rank_one
            W -= (LYAPUNOV_WEIGHT / ((1.0 + LYAPUNOV_WEIGHT) * s)) * np.outer(h, h)
        return W

    def weight(self, q: np.ndarray, g: np.ndarray | None = None) -> np.ndarray:
        """Pi; `g` as for `inverse_weight`."""
        m = self.model
        if self.weighting in _STATE_METRICS:
            Pi = self._symmetric(pin.computeMinverse(m.model, m.data, q))
        elif self.weighting == "diagonal":
            Pi = np.diag(self.weights)
        else:
            Pi = np.eye(self.n)
        if self.weighting == "lyapunov":
            rank_one = self._rank_one(self._symmetric(pin.crba(m.model, m.data, q)), g)
            if rank_one is not None:
                g = self._g
                Pi += (LYAPUNOV_WEIGHT / rank_one[1]) * np.outer(g, g)
        return Pi

    def _rank_one(self, M: np.ndarray, g):
        """(h = M g, s = g^T M g) of lyapunov's term, or None (another metric, or g = 0)."""
        if self.weighting != "lyapunov":
            return None
        self._g = g = np.asarray(self.gradient() if g is None else g, dtype=float)
        h = M @ g
        s = float(g @ h)
        return (h, s) if s > 0.0 and np.isfinite(s) else None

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
        if self.weighting not in _STATE_METRICS:  # separable: the closed form
            return self._finish(self._clip(tau_0))
        return self._iterative(q, tau_0)

    def _iterative(self, q: np.ndarray, tau_0: np.ndarray) -> np.ndarray:
        """The configured solver, whatever the weighting (the tests check the closed form)."""
        tau = self._primal(q, tau_0) if self.solver == "primal" else self._dual(q, tau_0)
        if tau is None:
            self.fallbacks += 1
            tau = tau_0
        return self._finish(self._clip(tau))  # removes the solvers' tolerance

    def _clip(self, tau: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(tau, self.tau_min), self.tau_max)  # np.clip: 2.5x slower

    def _finish(self, tau: np.ndarray) -> np.ndarray:
        at_limit = (tau >= self.tau_max - self._limit_tol) | (tau <= self.tau_min + self._limit_tol)
        self.active_limits = int(np.count_nonzero(at_limit))
        self.steps_with_active_limits += self.active_limits > 0
        return tau

    # --- primal: OSQP ------------------------------------------------------------------
    def _setup_osqp(self) -> None:
        import osqp  # here: osqp (with jinja2) and scipy.sparse take ~0.1 s to import
        import scipy.sparse as sp

        self._solved = osqp.SolverStatus.OSQP_SOLVED
        Pi = self.weight(self.model.neutral(), np.zeros(self.n))
        P = sp.csc_matrix((Pi[self._csc], self._csc), shape=(self.n, self.n))
        self._osqp = osqp.OSQP()
        self._osqp.setup(P, np.zeros(self.n), sp.identity(self.n, format="csc"), self.tau_min,
                         self.tau_max, verbose=False, polishing=True, warm_starting=True,
                         eps_abs=self.tol, eps_rel=self.tol, max_iter=_OSQP_MAX_ITER,
                         polish_refine_iter=5, scaling=0)  # scaling: polish fails on M^-1
        # osqp's Python wrapper spends ~20 us a solve building its result namespaces; its
        # extension object takes the same updates and solve directly (osqp >= 1.0)
        ext = getattr(self._osqp, "_solver", None)
        self._ext = ext if all(hasattr(ext, f) for f in (
            "update_data_vec", "update_data_mat", "solve", "info", "solution")) else None

    def _primal(self, q, tau_0):
        Pi = self.weight(q)
        Px = Pi[self._csc] if self.weighting in _STATE_METRICS else None
        ext = self._ext
        if ext is None:
            self._osqp.update(q=-Pi @ tau_0, **({} if Px is None else {"Px": Px}))
            result = self._osqp.solve(raise_error=False)  # a failure is a counted fallback
            status, x = result.info.status_val, result.x
        else:
            ext.update_data_vec(q=-Pi @ tau_0, l=None, u=None)
            if Px is not None:
                ext.update_data_mat(P_x=Px, P_i=None, A_x=None, A_i=None)
            ext.solve()
            status, x = ext.info.status_val, ext.solution.x
        return x if status == self._solved else None

    # --- dual: active set on the multipliers, Hildreth as its warm start ---------------
    def _dual(self, q, tau_0):
        W = self.inverse_weight(q)
        lam = self._lam
        budget = self.max_iter
        # A primal-dual active-set iteration (PDAS) from the last step's active set, then
        # from the violated bounds: exact face solves, so it is blind to the conditioning of W.
        if lam.any():
            done, used = self._active_set(W, tau_0, lam[0::2] > 0.0, lam[1::2] > 0.0, budget)
            if done:
                return self._tau
            budget -= used
        done, used = self._active_set(W, tau_0, tau_0 > self.tau_max, tau_0 < self.tau_min,
                                      budget)
        if done:
            return self._tau
        budget -= used
        # PDAS can cycle where W is no M-matrix (M(q) far from diagonal): a few Hildreth
        # sweeps from lambda = 0 (a stale lambda may be far off) warm start a monotone
        # active-set method on lambda >= 0, which cannot cycle.
        lam[:] = 0.0
        tau = np.array(tau_0, dtype=float)
        diag = np.diag(W)
        for _ in range(min(budget, _HILDRETH_SWEEPS)):
            budget -= 1
            for j in range(self.n):
                for k, sign, bound in ((2 * j, 1.0, self.tau_max[j]),
                                       (2 * j + 1, -1.0, -self.tau_min[j])):
                    slack = bound - sign * tau[j]
                    new = max(0.0, lam[k] - slack / diag[j])
                    if new != lam[k]:
                        tau -= (sign * (new - lam[k])) * W[:, j]
                        lam[k] = new
        if self._monotone_active_set(W, tau_0, budget):
            return self._tau
        self._lam[:] = 0.0
        return None

    def _monotone_active_set(self, W, tau_0, budget) -> bool:
        """Primal active-set method on the dual from the feasible self._lam (docs/math.md section 7;
        cannot cycle). True (lambda, tau set) once the KKT conditions hold."""
        lam = self._lam
        mu = lam[0::2] - lam[1::2]  # lambda_up - lambda_low per joint
        upper, lower = mu > 0.0, mu < 0.0
        for _ in range(budget + 1):
            J = np.flatnonzero(upper | lower)
            up = upper[J]
            sign = np.where(up, 1.0, -1.0)
            bound = np.where(up, self.tau_max[J], self.tau_min[J])
            target = np.zeros(self.n)
            if len(J):
                target[J] = np.linalg.solve(W[J][:, J], tau_0[J] - bound)
            wrong = sign * target[J] < -self.tol
            if wrong.any():  # ratio test: the step to target ends where a multiplier hits 0
                now, new = sign[wrong] * mu[J[wrong]], sign[wrong] * target[J[wrong]]
                ratios = now / (now - new)
                i = int(np.argmin(ratios))
                mu[J] += ratios[i] * (target[J] - mu[J])
                out = J[np.flatnonzero(wrong)[i]]
                mu[out] = 0.0
                upper[out] = lower[out] = False
                continue
            mu = target
            tau = tau_0 - W @ mu
            tau[J] = bound
            over, under = tau - self.tau_max, self.tau_min - tau
            j = int(np.argmax(np.maximum(over, under)))
            if max(over[j], under[j]) <= self._limit_tol:
                lam[:] = 0.0
                lam[2 * J] = np.maximum(mu[J], 0.0)
                lam[2 * J + 1] = np.maximum(-mu[J], 0.0)
                self._tau = tau
                return True
            if over[j] > under[j]:
                upper[j] = True
            else:
                lower[j] = True
        return False

    def _active_set(self, W, tau_0, upper, lower, budget):
        """PDAS from the guess (upper, lower) (docs/math.md section 7). Returns (KKT holds, face
        solves beyond the first); stops on a repeated set or when the budget is spent."""
        seen = None  # the sets tried, made on the first miss (the usual step needs one solve)
        for used in range(budget + 1):
            J = np.flatnonzero(upper | lower)
            up = upper[J]
            bound = np.where(up, self.tau_max[J], self.tau_min[J])
            if len(J):
                mu = np.linalg.solve(W[J][:, J], tau_0[J] - bound)  # lambda_up - lambda_low
                tau = tau_0 - W[:, J] @ mu
                tau[J] = bound  # exactly on the face (no roundoff): identity is clipping
                keep = np.where(up, mu, -mu) >= -self.tol
            else:
                tau, mu, keep = np.array(tau_0, dtype=float), np.zeros(0), np.zeros(0, bool)
            over = tau - self.tau_max
            under = self.tau_min - tau
            if keep.all() and max(over.max(), under.max()) <= self._limit_tol:
                self._lam[:] = 0.0
                self._lam[2 * J] = np.maximum(mu, 0.0)
                self._lam[2 * J + 1] = np.maximum(-mu, 0.0)
                self._tau = tau
                return True, used
            if seen is None:
                seen = {(upper.tobytes(), lower.tobytes())}
            upper, lower = over > self._limit_tol, under > self._limit_tol
            upper[J[up & keep]] = True
            lower[J[~up & keep]] = True
            key = (upper.tobytes(), lower.tobytes())
            if key in seen:
                break
            seen.add(key)
        return False, used


def _vector(value, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


def resolve_weighting(weighting: str, law) -> str:
    """"default" -> the law's `default_qp_weighting`; any other name itself."""
    return law.default_qp_weighting if weighting == "default" else weighting
