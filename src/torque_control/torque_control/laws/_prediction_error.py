"""The adaptive laws' prediction-error term (docs/math.md sections 3 and 6)."""

from __future__ import annotations

import math

import numpy as np

from .base import copied_attributes, put_attributes


# A joint this close to a position limit [rad or m] may be on its stop, whose constraint
# torque no rigid-body model holds (PyBullet's stops: up to 25000 N m of prediction error).
STOP_MARGIN = 1e-3


class PredictionError:
    """pi^_dot += -beta Gamma^-1 Y_p^T eps_p / (nu + tr(Y_p Gamma^-1 Y_p^T)),

        eps_p = Y_p pi^ - tau_p,  Y_p = Y(q_-, v_-, (v - v_-)/dt),

    (q_-, v_-) the previous state, tau_p the torque applied there (`applied`) less the law's
    friction torque Y_f theta_f^ there (the rigid-body regressor has no friction). Off on a step
    from or to a state with a joint within STOP_MARGIN of a position limit (docs/math.md
    section 6)."""

    def __init__(self, model):
        self.model = model
        lower, upper = model.limits.lower, model.limits.upper
        margin = np.minimum(STOP_MARGIN, 0.25 * (upper - lower))
        self._off_stops = list(zip((lower + margin).tolist(), (upper - margin).tolist()))
        self.reset()

    def reset(self) -> None:
        self._prev = None
        self._at_stop = False  # of the state of the last `rate` call
        self.norm = 0.0  # ||eps_p|| of the last step [N m]

    def get_state(self) -> dict:
        return copied_attributes(self, ("_prev", "_at_stop", "norm"))

    def set_state(self, state: dict) -> None:
        put_attributes(self, state)

    def at_stop(self, q) -> bool:
        # a Python loop: a quarter of the time of the numpy comparisons on a few joints
        for x, (lo, hi) in zip(q.tolist(), self._off_stops):
            if not lo < x < hi:
                return True
        return False

    def rate(self, q, v, dt, estimate, gains) -> np.ndarray | None:
        """The term's pi^_dot (None on the first step, when off, or at a stop)."""
        self._at_stop = self.at_stop(q)
        if self._prev is None or not dt > 0.0 or gains.prediction_rate == 0.0:
            return None
        q_p, v_p, tau_p, stop_p, friction_p = self._prev
        if stop_p or self._at_stop:
            return None
        Y = self.model.regressor(q_p, v_p, (v - v_p) / dt)
        eps = Y @ estimate.pi_hat - tau_p
        if friction_p is not None:
            eps += friction_p
        self.norm = math.sqrt(float(eps @ eps))  # (np.linalg.norm: 5x the time here)
        Ys = Y * estimate.gamma_inv_sqrt  # tr(Y Gamma^-1 Y^T) = ||Y Gamma^-1/2||_F^2
        norm = gains.prediction_normalization + float(np.vdot(Ys, Ys))
        return (-gains.prediction_rate / norm) * (estimate.gamma_inv * (Y.T @ eps))

    def remember(self, q, v, tau, friction=None) -> None:
        """The state of this step's `rate` call, its command and the command's friction torque
        (None: none)."""
        self._prev = (q.copy(), v.copy(), np.array(tau, dtype=float), self._at_stop,
                      None if friction is None else np.array(friction, dtype=float))

    def applied(self, tau) -> bool:
        """Replace the command by the applied torque; returns whether the model held (the command
        applied unchanged, no joint at a stop)."""
        if self._prev is None:
            return True
        command = self._prev[2]
        # exact: the controller and the plant pass an unchanged command on bit for bit
        held = not (self._prev[3] or (tau != command).any())
        command[:] = tau
        return held
