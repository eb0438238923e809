"""Tracking metrics of a run, e_k = q_d(t_k) - q(t_k): rms_error = sqrt(mean_k ||e_k||^2),
max_error = max_k ||e_k|| [rad], per joint rms / max of |e_i|; final_rms_error over the last
20 % of the samples."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

FINAL_FRACTION = 0.2
_AT_LIMIT_TOL = 1e-6  # [N m]: an applied torque this close to a limit counts as saturated


@dataclass(frozen=True)
class Metrics:
    rms_error: float            # [rad]
    max_error: float            # [rad]
    final_rms_error: float      # [rad]
    rms_error_per_joint: tuple  # [rad]
    max_error_per_joint: tuple  # [rad]
    max_abs_torque: float       # max_k,i |tau_cmd| [N m]
    max_abs_torque_per_joint: tuple
    limit_violations: int       # samples (step, joint) with tau_cmd outside [tau_min, tau_max]
    saturation_time: float      # [s] with at least one applied torque at its limit
    duration: float             # [s] covered by the samples

    def as_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def tracking_metrics(dt: float, q, q_d, tau_cmd, tau_applied, tau_min, tau_max) -> Metrics:
    """Metrics of K samples every dt [s]: q, q_d, tau_cmd, tau_applied (K, n); tau_min, tau_max
    (n,) [N m]."""
    e = np.asarray(q_d) - np.asarray(q)
    tau_cmd = np.asarray(tau_cmd)
    tau_applied = np.asarray(tau_applied)
    norm2 = np.sum(e ** 2, axis=1)
    final = norm2[int(np.floor((1.0 - FINAL_FRACTION) * len(norm2))):]
    outside = (tau_cmd > tau_max) | (tau_cmd < tau_min)
    at_limit = ((tau_applied >= tau_max - _AT_LIMIT_TOL)
                | (tau_applied <= tau_min + _AT_LIMIT_TOL))
    return Metrics(
        rms_error=float(np.sqrt(np.mean(norm2))),
        max_error=float(np.sqrt(np.max(norm2))),
        final_rms_error=float(np.sqrt(np.mean(final))),
        rms_error_per_joint=tuple(np.sqrt(np.mean(e ** 2, axis=0)).tolist()),
        max_error_per_joint=tuple(np.max(np.abs(e), axis=0).tolist()),
        max_abs_torque=float(np.max(np.abs(tau_cmd))),
        max_abs_torque_per_joint=tuple(np.max(np.abs(tau_cmd), axis=0).tolist()),
        limit_violations=int(np.count_nonzero(outside)),
        saturation_time=float(np.count_nonzero(np.any(at_limit, axis=1)) * dt),
        duration=float(len(norm2) * dt),
    )
