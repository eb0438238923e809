"""Joint friction as the model sees it: viscous + Coulomb with a smoothed sign (docs/identify.md).

    tau_f(v) = b v + f_c tanh(v / v_s)

is the torque the actuator spends on friction (the plant's `effects.Friction` subtracts it
from the applied torque), so M a + C v + g + tau_f(v) = tau. It is linear in the coefficients
b, f_c (N m s/rad and N m per joint): tau_f = Y_f(v) (b, f_c), Y_f = [diag(v), diag(tanh(v/v_s))],
the friction columns appended to the rigid-body regressor Y(q, v, a).
"""

from __future__ import annotations

import numpy as np

from .errors import TorqueControlError

SMOOTHING_VELOCITY = 0.05  # [rad/s] v_s: the friction scenario's (torque_control_sim.scenarios)


def _smoothing(v_s: float) -> float:
    if not (np.isfinite(v_s) and v_s > 0.0):
        raise TorqueControlError(f"friction smoothing velocity must be > 0 rad/s, got {v_s}")
    return float(v_s)


def friction_torque(v, viscous, coulomb, smoothing: float = SMOOTHING_VELOCITY) -> np.ndarray:
    """tau_f = b v + f_c tanh(v / v_s) [N m], per joint (b, f_c scalars or per joint).
    Raises TorqueControlError: v_s not > 0."""
    v = np.asarray(v, dtype=float)
    return np.asarray(viscous) * v + np.asarray(coulomb) * np.tanh(v / _smoothing(smoothing))


def friction_regressor(v, smoothing: float = SMOOTHING_VELOCITY) -> np.ndarray:
    """Y_f(v) (n, 2n) with Y_f (b, f_c) = tau_f(v): viscous columns first, then Coulomb.
    Raises TorqueControlError: v_s not > 0."""
    v = np.asarray(v, dtype=float)
    return np.hstack([np.diag(v), np.diag(np.tanh(v / _smoothing(smoothing)))])


def regressor_with_friction(model, q, v, a, smoothing: float = SMOOTHING_VELOCITY) -> np.ndarray:
    """[Y(q, v, a), Y_f(v)] (n, 10 bodies + 2n): times (pi, b, f_c) it is
    M a + C v + g + tau_f(v)."""
    return np.hstack([model.regressor(q, v, a), friction_regressor(v, smoothing)])


def friction_column_names(joint_names) -> list[str]:
    """Names of the friction columns, in `friction_regressor`'s order."""
    return ([f"viscous[{j}]" for j in joint_names] + [f"coulomb[{j}]" for j in joint_names])


class JointFriction:
    """The controller's friction model tau_f^(v) = b v + f_c tanh(v / v_s) (settings
    `friction.viscous`, `friction.coulomb`, `friction.smoothing`): b, f_c >= 0 per joint
    [N m s/rad, N m], v_s > 0 [rad/s]. `theta` = (b, f_c), the friction columns' parameters.
    Raises TorqueControlError: a negative or non-finite coefficient, v_s not > 0."""

    def __init__(self, n: int, viscous=0.0, coulomb=0.0, smoothing: float = SMOOTHING_VELOCITY):
        self.viscous = np.broadcast_to(np.asarray(viscous, dtype=float), (n,)).copy()
        self.coulomb = np.broadcast_to(np.asarray(coulomb, dtype=float), (n,)).copy()
        for name, x in (("viscous", self.viscous), ("coulomb", self.coulomb)):
            if not np.all(np.isfinite(x)) or np.any(x < 0.0):
                raise TorqueControlError(f"friction.{name}: must be finite and >= 0, got "
                                         f"{x.tolist()}")
        self.smoothing = _smoothing(smoothing)
        self.active = bool(np.any(self.viscous > 0.0) or np.any(self.coulomb > 0.0))

    @property
    def theta(self) -> np.ndarray:
        return np.concatenate([self.viscous, self.coulomb])

    def torque(self, v) -> np.ndarray:
        return friction_torque(v, self.viscous, self.coulomb, self.smoothing)

    def regressor(self, v) -> np.ndarray:
        return friction_regressor(v, self.smoothing)

    def __eq__(self, other) -> bool:
        return (isinstance(other, JointFriction) and self.smoothing == other.smoothing
                and np.array_equal(self.theta, other.theta))

    __hash__ = None
