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
    It does not keep every body physically consistent (|m c|^2 / m may exceed I): the law
    that inverts M^ guards it.
    """

    def __init__(self, pi_0: np.ndarray):
        self.pi_0 = pi_0.copy()
        self.pi_hat = pi_0.copy()
        self.rate = np.zeros_like(pi_0)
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
        np.clip(self.pi_hat, self.lower, self.upper, out=self.pi_hat)
        return dt

    def seed(self, pi_hat: np.ndarray) -> None:
        """Set the estimate (e.g. from another law at a switch), projected onto the box."""
        np.clip(pi_hat, self.lower, self.upper, out=self.pi_hat)

    def lyapunov_term(self, pi: np.ndarray) -> float:
        """pi~^T Gamma pi~ with pi~ = pi^ - pi."""
        err = self.pi_hat - pi
        return float(err @ (self.gamma * err))
