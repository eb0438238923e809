"""Unmodelled joint torques the plant adds to the actuator torque: friction and disturbances."""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from torque_control.errors import TorqueControlError


@dataclass(frozen=True)
class Friction:
    """tau_f = -(b v + f_c tanh(v / v_s)): viscous b [N m s/rad], Coulomb f_c [N m] smoothed
    over v_s [rad/s] (a smooth sign, so the step stays well posed at v = 0)."""

    viscous: np.ndarray | float = 0.0
    coulomb: np.ndarray | float = 0.0
    smoothing_velocity: float = 0.01

    def __post_init__(self):
        if np.any(np.asarray(self.viscous) < 0) or np.any(np.asarray(self.coulomb) < 0):
            raise TorqueControlError("friction coefficients must be >= 0")
        if not self.smoothing_velocity > 0.0:
            raise TorqueControlError("friction smoothing velocity must be > 0 rad/s")

    def torque(self, v: np.ndarray) -> np.ndarray:
        return -(self.viscous * v + self.coulomb * np.tanh(v / self.smoothing_velocity))


class TorquePulses:
    """Seeded rectangular pulses of `width` [s], gaps width + Exp(mean_gap) [s], torques uniform
    in [-magnitude, magnitude] [N m] per joint, over [0, horizon] s."""

    def __init__(self, n: int, magnitude, seed: int = 0, mean_gap: float = 1.0,
                 width: float = 0.05, horizon: float = 600.0):
        if not (width > 0.0 and mean_gap > 0.0 and horizon > 0.0):
            raise TorqueControlError("disturbance width, mean gap and horizon must be > 0 s")
        rng = np.random.default_rng(seed)
        starts = []
        t = rng.exponential(mean_gap)
        while t < horizon:
            starts.append(t)
            t += width + rng.exponential(mean_gap)
        self.width = float(width)
        self.starts = starts
        magnitude = np.broadcast_to(np.asarray(magnitude, dtype=float), (n,))
        self.torques = rng.uniform(-1.0, 1.0, (len(starts), n)) * magnitude
        self._zero = np.zeros(n)

    def torque(self, t: float) -> np.ndarray:
        k = bisect.bisect_right(self.starts, t) - 1
        if k >= 0 and t - self.starts[k] < self.width:
            return self.torques[k]
        return self._zero
