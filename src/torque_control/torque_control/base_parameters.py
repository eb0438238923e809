"""Base parameters: the combinations of the regressor's parameters that joint torques determine.

For stacked rows W (N, p) of a regressor (rigid body, optionally with friction columns), QR
with column pivoting W P = Q R (scipy.linalg.qr) orders the columns by how much each adds;
the rank r is the count of |R_kk| > tol |R_00|. With P's first r columns the independent ones
(W_1) and the rest dependent (W_2 = W_1 K, K = R_11^-1 R_12 exactly):

    W pi = W_1 pi_b,   pi_b = pi_1 + K pi_2 = B pi   (B: r x p)

(Gautier 1991; FIGAROH's `get_baseParams`). `BaseParameters.structural(model)` finds the base
from random states within the limits, so it depends on the arm, not on a recording.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .errors import TorqueControlError
from .friction import SMOOTHING_VELOCITY, regressor_with_friction

RANK_TOLERANCE = 1e-8  # |R_kk| / |R_00| below it: a dependent column
STRUCTURAL_SAMPLES = 400  # random states stacked for `structural`


@dataclass(frozen=True)
class BaseParameters:
    independent: np.ndarray   # (r,) column indices of W_1, in pivot order
    dependent: np.ndarray     # (p - r,) the others
    combination: np.ndarray   # K (r, p - r): W_2 = W_1 K
    p: int                    # columns of the full regressor

    @property
    def rank(self) -> int:
        return int(self.independent.size)

    @classmethod
    def from_regressor(cls, W: np.ndarray, tolerance: float = RANK_TOLERANCE):
        """The base of stacked rows W (N, p). Raises TorqueControlError: W is not finite or
        has no column with any effect (all zero)."""
        W = np.asarray(W, dtype=float)
        if W.ndim != 2 or not np.all(np.isfinite(W)):
            raise TorqueControlError("base parameters: the stacked regressor must be a finite "
                                     "2-D array")
        _, R, perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
        diag = np.abs(np.diag(R))
        if diag.size == 0 or not diag[0] > 0.0:
            raise TorqueControlError("base parameters: no motion excites any parameter (the "
                                     "regressor is zero)")
        r = int(np.count_nonzero(diag > tolerance * diag[0]))
        K = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r:]) if r < W.shape[1] else \
            np.zeros((r, 0))
        K[np.abs(K) < 1e-10] = 0.0  # exact structural zeros stay zeros
        return cls(perm[:r].copy(), perm[r:].copy(), K, W.shape[1])

    @classmethod
    def structural(cls, model, friction: bool = True, seed: int = 0,
                   samples: int = STRUCTURAL_SAMPLES, smoothing: float = SMOOTHING_VELOCITY):
        """The base of `model`'s regressor (with friction columns: `friction`), from `samples`
        states drawn (seeded) uniformly within the position limits, |v|, |a| up to 1."""
        rng = np.random.default_rng(seed)
        lower, upper = model.limits.lower, model.limits.upper
        rows = []
        for _ in range(samples):
            q = rng.uniform(lower, upper)
            v, a = rng.uniform(-1.0, 1.0, (2, model.n))
            rows.append(regressor_with_friction(model, q, v, a, smoothing) if friction
                        else model.regressor(q, v, a))
        return cls.from_regressor(np.vstack(rows))

    def matrix(self) -> np.ndarray:
        """B (r, p) with pi_b = B pi."""
        B = np.zeros((self.rank, self.p))
        B[np.arange(self.rank), self.independent] = 1.0
        B[:, self.dependent] = self.combination
        return B

    def project(self, pi: np.ndarray) -> np.ndarray:
        """pi_b = pi_1 + K pi_2 of a full parameter vector (p,)."""
        pi = np.asarray(pi, dtype=float)
        return pi[self.independent] + self.combination @ pi[self.dependent]

    def columns(self, W: np.ndarray) -> np.ndarray:
        """W_1: the independent columns of rows W (N, p)."""
        return np.asarray(W)[:, self.independent]

    def names(self, full_names) -> list[str]:
        """Each base parameter as its independent column's name plus the dependent ones it
        absorbs, e.g. `m[link7] + 0.2 h_z[link7]`."""
        out = []
        for row, k in enumerate(self.independent):
            terms = [str(full_names[k])] + [
                f"{c:+.3g} {full_names[j]}" for c, j in zip(self.combination[row],
                                                            self.dependent) if c != 0.0]
            out.append(" ".join(terms))
        return out


def parameter_names(model) -> list[str]:
    """The 10 inertial parameters per body of `model.regressor`, named by body (its joint)."""
    fields = ("m", "h_x", "h_y", "h_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
    return [f"{f}[{joint}]" for joint in model.joint_names for f in fields]
