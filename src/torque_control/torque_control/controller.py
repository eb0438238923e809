"""The controller, one step per state, without ROS: what the `controller` node and the offline
replay both run, so that they cannot drift apart.

Settings are parameter-style values `{"controller_type": ..., "<law>.<gain>": ...,
"torque_qp.enabled"/"weighting"/"solver": ..., "torque_limits": [N m] (1 or n), "blend_time":
[s]}`, validated as a whole (`controller_settings`); a missing one takes its default (every
gain its design from the model, `design.default_values`), except `torque_limits`; keys the
core does not know are ignored.

    c = Controller(model, values)
    c.set_trajectory(sampled, start_ns)  # 0 or None: it starts at the next state
    tau = c.compute(stamp_ns, q, v)      # sample at (stamp - start) 1e-9 s, law at stamp 1e-9 s
    c.apply({"controller_type": "passivity"})  # all or nothing; blends in from the next step

Per step: q_d, v_d, a_d = trajectory.sample(...), tau = the law behind a `BumplessSwitch`
(a new law or new gains of the active one blend in over `blend_time`), then the torque QP
when enabled. `reference`, `error`, `saturated` (before the QP), `law_state()`, `pi_hat`
describe the last step.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np

from .blend import BumplessSwitch
from .design import default_values
from .errors import GainError, TorqueControlError
from .gains import Gains
from .laws import gains_class, law_names, make_law
from .torque_qp import SOLVERS, WEIGHTINGS, TorqueQP

_QP = inspect.signature(TorqueQP).parameters
DEFAULTS = {"controller_type": "pd_gravity", "torque_qp.enabled": False,
            "torque_qp.weighting": _QP["weighting"].default,
            "torque_qp.solver": _QP["solver"].default, "blend_time": 0.05}


def number_or_numbers(name: str, value):
    """A parameter value as float or tuple of floats; anything else is a GainError."""
    if isinstance(value, (bool, str)) or value is None:
        raise GainError(f"{name}: must be a number or an array of numbers, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    try:
        return tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise GainError(f"{name}: must be a number or an array of numbers, got {value!r}") \
            from None


def joint_vector(name: str, value, n: int) -> np.ndarray:
    """A per-joint value: 1 (for every joint) or n finite values."""
    values = np.asarray(number_or_numbers(name, value), dtype=float).ravel()
    if values.size not in (1, n) or not np.all(np.isfinite(values)):
        raise TorqueControlError(f"{name}: expected 1 or {n} finite values, got "
                                 f"{values.tolist()}")
    return np.broadcast_to(values, (n,)).copy()


def positive_seconds(key: str, x) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0.0 < x < math.inf:
        raise TorqueControlError(f"{key}: must be a finite number > 0 s, got {x!r}")
    return float(x)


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


def controller_settings(values: dict, n: int) -> ControllerSettings:
    """Validate a full set of values; raise TorqueControlError with the first reason (the
    parameter's name first)."""
    values = {**DEFAULTS, **values}
    law = values["controller_type"]
    if law not in law_names():
        raise TorqueControlError(f"controller_type: unknown controller {law!r}; valid names: "
                                 f"{', '.join(law_names())}")
    gains = {name: gains_from_values(name, values, n) for name in law_names()}
    for key, choices in (("torque_qp.weighting", WEIGHTINGS), ("torque_qp.solver", SOLVERS)):
        if values[key] not in choices:
            raise TorqueControlError(f"{key}: unknown {values[key]!r}; valid: "
                                     f"{', '.join(choices)}")
    if "torque_limits" not in values:
        raise TorqueControlError("torque_limits: not set")
    limits = joint_vector("torque_limits", values["torque_limits"], n)
    if np.any(limits <= 0.0):
        raise TorqueControlError(f"torque_limits: must be > 0 N m, got {limits.tolist()}")
    return ControllerSettings(law, gains, bool(values["torque_qp.enabled"]),
                              values["torque_qp.weighting"], values["torque_qp.solver"], limits,
                              positive_seconds("blend_time", values["blend_time"]))


class Controller:
    """See the module docstring."""

    def __init__(self, model, values: dict, defaults: dict | None = None):
        """`defaults`: the gain values a missing one takes (default: designed from the
        model, exact, `design.default_values`)."""
        self.model, self.n = model, model.n
        gains = {k for k in values if k.split(".", 1)[0] in law_names()}
        complete = len(gains) == sum(len(gains_class(law).field_specs()) for law in law_names())
        if defaults is None and not complete:
            defaults = default_values(model)
        self.values = {**(defaults or {}), **values}
        self.settings = controller_settings(self.values, self.n)
        self.switch = BumplessSwitch(self._make_law(self.settings), self.settings.blend_time)
        self.qp = self._make_qp(self.settings)
        self.trajectory = None   # SampledTrajectory being followed
        self.start_ns = None     # its start on the state clock; None: the next state
        self.reference = None    # (q_d, v_d, a_d) of the last step
        self.saturated = False   # the last step's torque before the QP exceeded the limits
        self._state = None       # (q, v) of the last step

    # --- settings -----------------------------------------------------------------------
    def validate(self, changes: dict) -> ControllerSettings:
        """The settings `changes` would give; raises (with the reason) if they are invalid."""
        return controller_settings({**self.values, **changes}, self.n)

    def apply(self, changes: dict) -> bool:
        """Validate, then apply all of `changes` from the next step on (nothing if invalid).
        A new law or new gains of the active one blend in (a new instance of the law;
        adaptive estimates carry over). Returns whether a blend started."""
        values = {**self.values, **changes}
        settings = controller_settings(values, self.n)
        old, self.values, self.settings = self.settings, values, settings
        self.switch.blend_time = settings.blend_time
        law = settings.controller_type
        blend = law != old.controller_type or settings.gains[law] != old.gains[law]
        if blend:
            self.switch.switch_to(self._make_law(settings))
        if (settings.qp_enabled, settings.qp_weighting, settings.qp_solver) != (
                old.qp_enabled, old.qp_weighting, old.qp_solver) or not np.array_equal(
                settings.torque_limits, old.torque_limits):
            self.qp = self._make_qp(settings)
        return blend

    def _make_law(self, settings: ControllerSettings):
        return make_law(settings.controller_type, self.model,
                        settings.gains[settings.controller_type])

    def _make_qp(self, settings: ControllerSettings):
        if not settings.qp_enabled:
            return None
        return TorqueQP(self.model, settings.qp_weighting, settings.qp_solver,
                        -settings.torque_limits, settings.torque_limits)

    # --- stepping -----------------------------------------------------------------------
    def set_trajectory(self, trajectory, start_ns: int | None = None) -> None:
        """Follow `trajectory` (a SampledTrajectory) from `start_ns` on the state clock
        (0 or None: from the next state)."""
        self.trajectory, self.start_ns = trajectory, (start_ns or None)

    def compute(self, stamp_ns: int, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The torque for the state (q, v) stamped `stamp_ns`."""
        if self.trajectory is None:
            raise TorqueControlError("no trajectory to follow")
        if self.start_ns is None:
            self.start_ns = stamp_ns
        self._state = (q, v)
        self.reference = self.trajectory.sample((stamp_ns - self.start_ns) * 1e-9)
        tau = self.switch.compute(stamp_ns * 1e-9, q, v, *self.reference)
        self.saturated = bool(np.any(np.abs(tau) > self.settings.torque_limits))
        if self.qp is not None:
            tau = self.qp.solve(q, tau)
        return tau

    @property
    def error(self) -> np.ndarray:
        """e = q_d - q then ed = v_d - v of the last step."""
        (q, v), (q_d, v_d, _) = self._state, self.reference
        return np.concatenate([q_d - q, v_d - v])

    @property
    def pi_hat(self):
        """The active law's parameter estimate (None unless it is adaptive)."""
        return getattr(self.switch.law, "pi_hat", None)

    @property
    def blending(self) -> bool:
        return self.switch.blending

    def law_state(self) -> dict:
        """The active law's signals and `blend_weight`."""
        return self.switch.state()
