"""The inputs every gains family designs its defaults from (docs/math.md section 11)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import TorqueControlError
from .trajectories import standard_sinusoid

BANDWIDTH = 20.0       # w [rad/s]
DAMPING = 1.0          # zeta
VELOCITY_MARGIN = 1.5  # sampled |v| range for the bounds, times the trajectory's max |v_d|
PERIOD = 1e-3          # [s] the loop period the defaults are designed for
MAX_PAYLOAD_DISTANCE = 10.0  # [m] a stated payload centre further out is a typo, not an arm


@dataclass(frozen=True)
class Uncertainty:
    """What the controller may assume about the truth: a payload in [lo, hi] kg at `payload_com`
    [m] in the last joint's frame, each link's mass and inertia scaled within [lo, hi]."""

    payload_mass: tuple = (0.0, 0.0)
    payload_com: tuple = (0.0, 0.0, 0.05)
    inertia_scale: tuple = (1.0, 1.0)
    viscous: tuple = (0.0,)  # [N m s/rad] |b - b^| per joint (1 or n values)
    coulomb: tuple = (0.0,)  # [N m] |f_c - f_c^| per joint (1 or n values)

    def validate(self) -> "Uncertainty":
        """Raise TorqueControlError naming the first implausible field; return self."""
        shapes = {"payload_mass": 2, "payload_com": 3, "inertia_scale": 2}
        for name, size in shapes.items():
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (size,) or not np.all(np.isfinite(value)):
                raise TorqueControlError(f"{name}: expected {size} finite values, got "
                                         f"{np.ravel(value).tolist()}")
        for name in ("viscous", "coulomb"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim != 1 or not value.size or not np.all(np.isfinite(value)) or \
                    np.any(value < 0.0):
                raise TorqueControlError(f"{name}: expected 1 or n finite values >= 0, got "
                                         f"{np.ravel(value).tolist()}")
        (m_lo, m_hi), (s_lo, s_hi) = self.payload_mass, self.inertia_scale
        if not 0.0 <= m_lo <= m_hi:
            raise TorqueControlError(f"payload_mass: expected 0 <= lo <= hi [kg], got "
                                     f"{list(self.payload_mass)}")
        if not 0.0 < s_lo <= 1.0 <= s_hi:
            raise TorqueControlError(f"inertia_scale: expected 0 < lo <= 1 <= hi, got "
                                     f"{list(self.inertia_scale)}")
        if np.linalg.norm(self.payload_com) > MAX_PAYLOAD_DISTANCE:
            raise TorqueControlError(f"payload_com: more than {MAX_PAYLOAD_DISTANCE:g} m from "
                                     f"the last joint, got {list(self.payload_com)}")
        return self

    def friction_bounds(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(|b - b^|, |f_c - f_c^|) per joint."""
        return (np.broadcast_to(np.asarray(self.viscous, float), (n,)),
                np.broadcast_to(np.asarray(self.coulomb, float), (n,)))

    @property
    def relative_range(self) -> float:
        return float(max(abs(1.0 - self.inertia_scale[0]), abs(self.inertia_scale[1] - 1.0)))


@dataclass
class DesignContext:
    """A design's inputs: `trajectory` (None: the standard sinusoid), loop period `dt` [s],
    `bandwidth` w [rad/s] and `damping` zeta of the PD part."""

    model: object
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    trajectory: object = None
    dt: float = PERIOD
    bandwidth: float = BANDWIDTH
    damping: float = DAMPING
    _samples: tuple | None = field(default=None, repr=False)

    @property
    def samples(self) -> tuple:
        """(q_d, v_d, a_d) arrays of the design motion (computed once)."""
        if self._samples is None:
            self._samples = _samples(self.model, self.trajectory)
        return self._samples

    @property
    def velocity_range(self) -> np.ndarray:
        """The |v| range the bounds are sampled over, per joint [rad/s]."""
        return VELOCITY_MARGIN * np.max(np.abs(self.samples[1]), axis=0)


def _samples(model, trajectory):
    """(q_d, v_d, a_d) of the design motion: a sampled one's points, else 2001 samples."""
    if trajectory is None:
        trajectory = standard_sinusoid(model)
    if hasattr(trajectory, "positions"):
        return trajectory.positions, trajectory.velocities, trajectory.accelerations
    times = np.linspace(0.0, trajectory.duration, 2001)
    q, v, a = (np.array(x) for x in zip(*(trajectory.sample(t) for t in times)))
    return q, v, a
