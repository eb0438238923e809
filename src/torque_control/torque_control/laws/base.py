"""The interface every control law implements; see `laws/__init__.py` for the registry."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..gains import Gains
from ..model import RobotModel


class ControlLaw:
    """tau = law(t, q, v, q_d, v_d, a_d). Holds gains and explicit state only.

    Subclasses set `name` (registry key), `Gains` (their frozen gain dataclass) and implement
    `compute` and `lyapunov`. `state()` exposes the internal signals worth logging.
    """

    name: ClassVar[str]
    Gains: ClassVar[type[Gains]]

    def __init__(self, model: RobotModel, gains: Gains | None = None):
        self.model = model
        self.n = model.n
        if gains is None:  # designed from this model (exact, no stated uncertainty)
            from ..design import default_gains

            gains = default_gains(model, self.name)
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

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, q_d: np.ndarray,
                v_d: np.ndarray, a_d: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def lyapunov(self) -> float:
        """The law's Lyapunov function V at the state of the last `compute` call."""
        raise NotImplementedError

    def state(self) -> dict:
        return {"V": self.lyapunov()}

    def describe(self) -> dict:
        """Choices of the design worth reporting (e.g. which M^), as text for diagnostics."""
        return {}
