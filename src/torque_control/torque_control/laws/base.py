"""The interface every control law implements; see `laws/__init__.py` for the registry."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..design_basis import DesignContext
from ..gains import Gains
from ..model import RobotModel


class ControlLaw:
    """tau = law(t, q, v, q_d, v_d, a_d); subclasses set `name`, `Gains`, `default_qp_weighting`,
    implement `compute`, `lyapunov`, and list in `STATE` / `STATE_PARTS` what `compute` changes.
    `friction` (a `friction.JointFriction`, None: none) is the model's tau_f^(v): every law
    adds it to its torque (`_friction_torque`; the adaptive ones their estimate of it)."""

    name: ClassVar[str]
    Gains: ClassVar[type[Gains]]
    default_qp_weighting: ClassVar[str]  # one of torque_qp.METRICS, chosen by measurement
    STATE: ClassVar[tuple[str, ...]] = ()
    STATE_PARTS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, model: RobotModel, gains: Gains | None = None, friction=None):
        self.model = model
        self.n = model.n
        self.set_friction(friction)
        if gains is None:  # designed from this model (exact, no stated uncertainty)
            gains = self.Gains.design(model, DesignContext(model))
        self.gains = self._checked(gains)
        self._configure()
        self.reset()

    def _checked(self, gains: Gains) -> Gains:
        if not isinstance(gains, self.Gains):
            raise TypeError(f"{self.name} takes {self.Gains.__name__}, got {type(gains).__name__}")
        return gains.validate(self.n)

    def _configure(self) -> None:
        """Derive matrices from the gains (called on construction and on set_gains)."""

    def set_gains(self, gains: Gains) -> None:
        """Validate and take new gains; the law's state (estimates, filters) is kept."""
        self.gains = self._checked(gains)
        self._configure()

    def reset(self) -> None:
        """Forget the internal state (estimates, filters)."""

    def set_friction(self, friction) -> None:
        """Take the model's new tau_f^ (a JointFriction or None) from the next `compute`."""
        self.friction = friction

    def _friction_torque(self, tau: np.ndarray, v: np.ndarray) -> np.ndarray:
        """tau + tau_f^(v) [N m] (tau itself without a friction model)."""
        return tau if self.friction is None else tau + self.friction.torque(v)

    def get_state(self) -> "LawState":
        """A copy of the law's state: a later `compute` does not change it."""
        return LawState(self.gains, copied_attributes(self, self.STATE),
                        {part: getattr(self, part).get_state() for part in self.STATE_PARTS})

    def set_state(self, state: "LawState") -> None:
        """Put the law back as at `get_state` (gains first); the state stays reusable."""
        if state.gains is not self.gains:
            self.set_gains(state.gains)
        put_attributes(self, state.values)
        for part, value in state.parts.items():
            getattr(self, part).set_state(value)

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, q_d: np.ndarray,
                v_d: np.ndarray, a_d: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def observe_applied(self, tau: np.ndarray) -> None:
        """The torque applied for the last `compute` [N m]; ignored unless a law learns from it."""

    def lyapunov(self) -> float:
        """The law's Lyapunov function V at the state of the last `compute` call."""
        raise NotImplementedError

    def lyapunov_torque_gradient(self) -> np.ndarray:
        """g = dV_dot/dtau [1/s] at the last `compute` (docs/math.md section 7)."""
        raise NotImplementedError

    def state(self) -> dict:  # the internal signals worth logging
        return {"V": self.lyapunov()}

    def describe(self) -> dict:
        """Choices of the design worth reporting (e.g. which M^), as text for diagnostics."""
        return {}


@dataclass(frozen=True)
class LawState:
    """A law's state, copied: its gains (frozen), attribute values and parts' states."""

    gains: Gains
    values: dict
    parts: dict


def copied(value: Any) -> Any:
    """A copy of a state value: arrays copied (also inside tuples), the rest immutable."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple):
        return tuple(copied(x) for x in value)
    return value


def copied_attributes(obj, names) -> dict:
    return {name: copied(getattr(obj, name)) for name in names}


def put_attributes(obj, values: dict) -> None:
    """Set the attributes to copies of `values` (arrays in place where shapes allow)."""
    for name, value in values.items():
        current = getattr(obj, name, None)
        if (isinstance(value, np.ndarray) and isinstance(current, np.ndarray)
                and current.shape == value.shape and current.dtype == value.dtype):
            current[...] = value
        else:
            setattr(obj, name, copied(value))
