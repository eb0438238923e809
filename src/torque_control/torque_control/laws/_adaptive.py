"""What the two adaptive laws share: Gamma, the projection box and the Euler update of pi^."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import bounds
from ..gains import Gains, gain_field


@dataclass(frozen=True)
class AdaptationGains(Gains):
    """Gamma = diag per body and kind of parameter (their units differ); rate = Gamma^-1."""

    gamma_mass: float | tuple = gain_field(1.0, "Gamma entry of each body's mass; rate 1/Gamma")
    gamma_first_moment: float | tuple = gain_field(1.0, "Gamma entry of each body's m c")
    gamma_inertia: float | tuple = gain_field(1.0, "Gamma entry of each body's inertia entries")
    parameter_range: float = gain_field(0.1, "projection box: each body's parameters within"
                                        " [1 - f, 1 + f] times the nominal", upper=0.99,
                                        lower_inclusive=True, per_joint=False)
    payload_mass_max: float = gain_field(5.0, "projection box: payload at the flange up to"
                                         " this mass [kg]", lower_inclusive=True,
                                         per_joint=False)
    payload_radius: float = gain_field(0.2, "projection box: payload centre of mass within"
                                       " this distance of the last joint frame [m]",
                                       lower_inclusive=True, per_joint=False)


class ParameterEstimate:
    """pi^ integrated by explicit Euler between calls, then projected onto the box.

    The box (bounds.parameter_box) contains every model of the stated uncertainty, and
    clipping is the projection in the Gamma metric (Gamma diagonal), so it never increases
    pi~^T Gamma pi~; it keeps the masses within [(1 - f) m_0, (1 + f) m_0 + payload_mass_max].
    The box alone does not keep every body physically consistent: the last body's first
    moment may reach +-payload_mass_max payload_radius while its inertia stays near I_0.

    With `physically_consistent` each body is then kept physically consistent, its inertia
    about the centre of mass positive semidefinite:

        I_c = I - S(h) / m >= 0,   S(h) = |h|^2 1 - h h^T,   h = m c,

    with I about the joint frame (the order of `RobotModel.parameters`). A body that violates
    it has its first moment moved back along the segment towards the nominal h_0,
    h <- h_0 + s (h - h_0), to the largest s in [0, 1] that satisfies it (within 1/289 of the
    step, on the consistent side). For fixed m and I the consistent h form a convex set (per
    direction x, |h x x|^2 <= m x^T I x), so from a consistent h_0 the segment leaves it
    once, and it stays in the box. m and I are left as they are; if h_0 is itself
    inconsistent with them (e.g. I seeded indefinite) the body is left to the law's M^
    guard. Unlike clipping this is not the Gamma-metric projection, so it may raise
    pi~^T Gamma pi~ when it acts (only when pi^ leaves the physical set).
    """

    def __init__(self, pi_0: np.ndarray, physically_consistent: bool = False):
        self.pi_0 = pi_0.copy()
        self.pi_hat = pi_0.copy()
        self.rate = np.zeros_like(pi_0)
        self.physically_consistent = physically_consistent
        self._h_0 = pi_0.reshape(-1, 10)[:, 1:4].copy()
        self.reset()

    def configure(self, gains: AdaptationGains, n: int) -> None:
        """Take Gamma and the box from the gains; the estimate is kept (projected)."""
        per_body = [gains.vector(name, n) for name in
                    ("gamma_mass", "gamma_first_moment", "gamma_inertia")]
        self.gamma = np.concatenate([np.repeat([m, c, i], [1, 3, 6])
                                     for m, c, i in zip(*per_body)])
        self.gamma_inv = 1.0 / self.gamma
        self.lower, self.upper = bounds.parameter_box(
            self.pi_0, gains.parameter_range, gains.payload_mass_max, gains.payload_radius)
        self.seed(self.pi_hat)

    def reset(self) -> None:
        self.pi_hat[:] = self.pi_0
        self.rate[:] = 0.0
        self._t_prev = None

    def advance(self, t: float) -> float:
        """pi^ += dt * (rate of the previous call); returns dt (0 on the first call)."""
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        self.pi_hat += dt * self.rate
        self._project()
        return dt

    def seed(self, pi_hat: np.ndarray) -> None:
        """Set the estimate (e.g. from another law at a switch), projected as in `advance`."""
        self.pi_hat[:] = pi_hat
        self._project()

    def restart(self, pi_hat: np.ndarray, t: float) -> None:
        """Continue from an estimate known at time t (a replay after a gap in the recording):
        the next `advance(t)` keeps it, as the estimate's own update would have left it."""
        self.pi_hat[:] = pi_hat
        self.rate[:] = 0.0
        self._t_prev = t

    def _project(self) -> None:
        np.clip(self.pi_hat, self.lower, self.upper, out=self.pi_hat)
        if self.physically_consistent:
            keep_physically_consistent(self.pi_hat.reshape(-1, 10), self._h_0)

    def lyapunov_term(self, pi: np.ndarray) -> float:
        """pi~^T Gamma pi~ with pi~ = pi^ - pi."""
        err = self.pi_hat - pi
        return float(err @ (self.gamma * err))


_INERTIA_INDEX = np.array([[4, 5, 7], [5, 6, 8], [7, 8, 9]])  # pinocchio's Ixx Ixy Iyy Ixz Iyz Izz
_GRID = 16     # segment points per refinement round
_ROUNDS = 2    # (_GRID + 1)^2 = 289 subintervals of the segment


def _scaled_central_inertia(m, h, inertia) -> np.ndarray:
    """m I_c = m I - S(h), (..., 3, 3): positive semidefinite exactly when I_c is (m > 0)."""
    hh = np.einsum("...i,...i->...", h, h)[..., None, None]
    return m[..., None, None] * inertia - hh * np.eye(3) + h[..., :, None] * h[..., None, :]


def keep_physically_consistent(bodies: np.ndarray, h_0: np.ndarray) -> None:
    """Move each inconsistent body's first moment towards h_0 (see `ParameterEstimate`);
    `bodies` (n, 10) is modified in place."""
    m, h, inertia = bodies[:, 0], bodies[:, 1:4], bodies[:, _INERTIA_INDEX]
    bad = np.linalg.eigvalsh(_scaled_central_inertia(m, h, inertia))[:, 0] < 0.0
    for b in np.flatnonzero(bad):
        step = h[b] - h_0[b]
        if np.linalg.eigvalsh(_scaled_central_inertia(m[b], h_0[b], inertia[b]))[0] < 0.0:
            continue  # no point of the segment is consistent: the M^ guard handles it
        lo, hi = 0.0, 1.0  # consistent at lo, not at hi
        for _ in range(_ROUNDS):
            s = np.linspace(lo, hi, _GRID + 2)[1:-1]
            ok = np.linalg.eigvalsh(_scaled_central_inertia(
                np.full(_GRID, m[b]), h_0[b] + s[:, None] * step, inertia[b]))[:, 0] >= 0.0
            k = int(np.count_nonzero(ok))  # consistent up to a point, then not (convexity)
            lo, hi = (s[k - 1] if k > 0 else lo), (s[k] if k < _GRID else hi)
        bodies[b, 1:4] = h_0[b] + lo * step


class EstimatedParameters:
    """`pi_hat` of an adaptive law (its `estimate`): read, or seeded from another law's."""

    estimate: ParameterEstimate

    @property
    def pi_hat(self) -> np.ndarray:
        return self.estimate.pi_hat

    @pi_hat.setter
    def pi_hat(self, value: np.ndarray) -> None:
        self.estimate.seed(value)
