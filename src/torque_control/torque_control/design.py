"""Default gains designed from the model at hand: what `sim`, `scenarios`, the fixtures and
the controller node all run with. Nothing here knows a robot.

- Kp, Kv from a bandwidth w and damping ratio zeta: acceleration level (inverse dynamics
  laws) Kp = w^2, Kv = 2 zeta w per joint; torque level (PD + gravity, passivity laws)
  Kp = m_ref w^2, Kv = 2 zeta w m_ref with m_ref each joint's reference inertia, the
  geometric mean of the smallest and largest M_ii(q) over the joint range
  (`bounds.reference_inertia`; kg m^2 for a revolute joint, kg for a prismatic one).
- Robust inverse dynamics: rho, alpha, M^ from the sampled bounds of the stated uncertainty
  (`bounds.inverse_dynamics_bounds`), Q_M = max_t ||a_d||, velocities sampled up to
  1.5 max_t |v_d| per joint; the boundary layer (when chosen) eps >= (1 + alpha) rho ||P22|| dt.
- Passivity robust: rho = ||pi - pi_0|| at the farthest corner of the parameter box; the
  boundary layer (when chosen) eps = 5 rho dt max lambda_max(M^-1 Y Y^T) over the joint
  space (`laws.passivity_robust.max_regressor_gain`): a fifth of the per-step stability limit.
- Adaptive laws: the projection box of the stated uncertainty (each body's parameters within
  [1 - f, 1 + f] of the nominal, the payload at the last body), and per body
  Gamma^-1 = gamma S^2 with S the box's half width of each kind of parameter (mass, m c,
  inertia): the update runs in the box's normalized units theta = S^-1 pi, so one rate
  gamma fits every body and every arm; gamma puts the adaptation's fastest mode at
  ADAPTATION_BANDWIDTH w for the excitation of the reference motion (each law's
  `adaptation_rate`). Both adaptive laws add the normalized prediction-error term
  (`laws._prediction_error.PredictionError`) with beta = PREDICTION_RATE and nu the mean of
  tr(Y Gamma^-1 Y^T) along the motion.

`Uncertainty` is what the controller is told about the truth; none stated: the exact model.
Each gains family designs its own part (`Gains.design(model, DesignContext)`, cooperatively
through its bases: the PD part in `gains`, the robust and adaptive parts in their laws'
files), so a new law needs no edit here.
"""

from __future__ import annotations

import numpy as np

from .design_basis import (BANDWIDTH, DAMPING, MAX_PAYLOAD_DISTANCE, PERIOD,
                           VELOCITY_MARGIN, DesignContext, Uncertainty)
from .gains import Gains
from .laws import gains_class, law_names

# the design's inputs, as its callers name them (design.Uncertainty, design.BANDWIDTH)
__all__ = ["BANDWIDTH", "DAMPING", "MAX_PAYLOAD_DISTANCE", "PERIOD", "VELOCITY_MARGIN",
           "DesignContext", "Uncertainty", "default_gains", "default_values"]


def default_gains(model, law: str, uncertainty: Uncertainty | None = None, trajectory=None,
                  dt: float = PERIOD, bandwidth: float = BANDWIDTH,
                  damping: float = DAMPING) -> Gains:
    """The gains of law `law` designed for `model` (see the module docstring).

    `trajectory`: the motion the bounds and the adaptation rate are designed for (default
    the standard sinusoid of the model); `dt` the loop period [s]."""
    context = DesignContext(model, uncertainty or Uncertainty(), trajectory, dt, bandwidth,
                            damping)
    return gains_class(law).design(model, context)


def default_values(model, uncertainty: Uncertainty | None = None, trajectory=None,
                   dt: float = PERIOD) -> dict:
    """{"<law>.<gain>": value} of every law's designed gains, as parameter values (lists
    for per-joint tuples): the controller's defaults."""
    values = {}
    for law in law_names():
        for name, value in default_gains(model, law, uncertainty, trajectory, dt).as_dict() \
                .items():
            values[f"{law}.{name}"] = _plain(value)
    return values


def _plain(value):
    """A gain as a parameter value: Python floats (a list for per-joint), strings as is."""
    if isinstance(value, str):
        return value
    if isinstance(value, (tuple, list, np.ndarray)):
        return [float(x) for x in value]
    return float(value)
