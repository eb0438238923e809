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


MAX_POSITION_NOISE = 0.1   # [rad] standard deviations above these are a typo, not a sensor
MAX_VELOCITY_NOISE = 10.0  # [rad/s]


class MeasurementNoise:
    """Seeded Gaussian noise on the measured state: q + N(0, q_std^2), v + N(0, v_std^2) per
    joint [rad, rad/s]; the same draws after every `reset`. Raises TorqueControlError: a
    standard deviation negative, non-finite or above MAX_POSITION_NOISE / MAX_VELOCITY_NOISE."""

    def __init__(self, n: int, q_std: float, v_std: float, seed: int = 0):
        for what, x, top in (("position", q_std, MAX_POSITION_NOISE),
                             ("velocity", v_std, MAX_VELOCITY_NOISE)):
            if not 0.0 <= x <= top:
                raise TorqueControlError(f"{what} noise: the standard deviation must be >= 0 "
                                         f"and <= {top:g}, got {x}")
        self.n, self.q_std, self.v_std, self.seed = n, float(q_std), float(v_std), seed
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def measure(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        draws = self._rng.standard_normal(2 * self.n)
        return q + self.q_std * draws[:self.n], v + self.v_std * draws[self.n:]
