"""The controller's settings validated as a whole: `controller_settings(values, n)` ->
`ControllerSettings`, each value by its rule in `torque_control.settings` (the node's own ones
too, so that the offline replay refuses what the node refuses), each law's gains by its
`Gains.validate`, and with `gain_limits` the sampled loop's stability at `control_period`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import settings
from .errors import GainError, TorqueControlError
from .friction import JointFriction
from .gain_limits import GainLimits
from .gains import Gains
from .laws import gains_class, law_class, law_names
from .state_guard import DEFAULT_MAX_STAMP_JUMP, DEFAULT_VELOCITY_FACTOR
from .torque_qp import resolve_weighting
from .value_rules import number_or_numbers

DEFAULTS = settings.defaults()
def gain_value(name: str, spec, value):
    """A parameter value for a gain field: one of its names for a choice field, else
    `number_or_numbers`."""
    if not spec.choices:
        return number_or_numbers(name, value)
    if not isinstance(value, str) or value not in spec.choices:
        raise GainError(f"{name}: must be one of {', '.join(spec.choices)}, got {value!r}")
    return value


def gains_from_values(law: str, values: dict, n: int) -> Gains:
    """The law's validated gains from {"<law>.<field>": value} (missing: the class default;
    `Controller` fills in the model's designed defaults first)."""
    cls = gains_class(law)
    fields = {spec.name: gain_value(f"{law}.{spec.name}", spec, values[f"{law}.{spec.name}"])
              for spec in cls.field_specs() if f"{law}.{spec.name}" in values}
    try:
        return cls(**fields).validate(n)
    except GainError as exc:
        raise GainError(f"{law}.{exc}") from None


@dataclass(frozen=True)
class ControllerSettings:
    """Everything the settings decide, validated as a whole."""

    controller_type: str
    gains: dict                # law name -> Gains
    qp_enabled: bool
    qp_weighting: str
    qp_solver: str
    torque_limits: np.ndarray  # [N m], symmetric, (n,)
    blend_time: float          # [s]
    position_margin: np.ndarray | None = None  # [rad] (n,); None: the model's default
    velocity_factor: float = DEFAULT_VELOCITY_FACTOR
    max_stamp_jump: float = DEFAULT_MAX_STAMP_JUMP   # [s]
    torque_rate_limit: np.ndarray | None = None      # [N m/s] (n,), inf: off
    control_period: float = 1e-3                     # [s]
    friction: JointFriction | None = None            # the model's tau_f^; None: none

    def __post_init__(self):
        rate = self.torque_rate_limit
        object.__setattr__(self, "rate_limited",
                           rate is not None and bool(np.any(np.isfinite(rate))))
        # The limits as Python floats: the per-step checks of `Controller` compare on them
        object.__setattr__(self, "limit_list", np.asarray(self.torque_limits, float).tolist())


def controller_settings(values: dict, n: int,
                        gain_limits: GainLimits | None = None) -> ControllerSettings:
    """Validate a full set of values (`settings.CONTROLLER`: each by its rule; the node's own
    ones too, so that the offline replay refuses what the node refuses); raise
    TorqueControlError with the first reason (the parameter's name first). With
    `gain_limits` (built for `control_period`) kp, kv must also keep the sampled loop
    stable."""
    values = {**DEFAULTS, **values}
    if "torque_limits" not in values:
        raise TorqueControlError("torque_limits: not set")
    checked = settings.check_known(values, n)
    gains = {name: gains_from_values(name, values, n) for name in law_names()}
    period = checked["control_period"]
    if gain_limits is not None:
        if gain_limits.period != period:
            gain_limits = GainLimits(period, gain_limits.inertia_min)
        for name in law_names():
            gain_limits.check(name, law_class(name), gains[name], n)
    limits = np.broadcast_to(np.asarray(checked["torque_limits"], float), (n,)).copy()
    friction = JointFriction(n, checked["friction.viscous"], checked["friction.coulomb"],
                             checked["friction.smoothing"])
    if np.any(friction.coulomb > limits):  # a friction no command could overcome: a typo
        raise TorqueControlError(f"friction.coulomb: must be <= torque_limits "
                                 f"{limits.tolist()}, got {friction.coulomb.tolist()}")
    margin = checked.get("state_guard.position_margin")
    rate = np.broadcast_to(np.asarray(checked["torque_rate_limit"], float), (n,))
    return ControllerSettings(
        checked["controller_type"], gains, checked["torque_qp.enabled"],
        checked["torque_qp.weighting"], checked["torque_qp.solver"], limits,
        checked["blend_time"],
        None if margin is None else np.broadcast_to(np.asarray(margin, float), (n,)).copy(),
        checked["state_guard.velocity_factor"], checked["state_guard.max_stamp_jump"],
        np.where(rate > 0.0, rate, np.inf), period, friction if friction.active else None)


def qp_metric(settings: ControllerSettings) -> str:
    """The metric the QP solves: `torque_qp.weighting`, "default" resolved for the law."""
    return resolve_weighting(settings.qp_weighting, law_class(settings.controller_type))
