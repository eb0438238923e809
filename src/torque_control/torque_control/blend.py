"""Bumpless switching between laws (docs/math.md section 14):
tau = (1 - s) tau_old + s tau_new, s from 0 to 1 over `blend_time` [s]."""

from __future__ import annotations

import numpy as np

from .errors import TorqueControlError

SHAPES = {"linear": (lambda x: x, 1.0), "smooth": (lambda x: x * x * (3.0 - 2.0 * x), 1.5)}


class _Blend:
    def __init__(self, old, new, t_start: float, blend_time: float, shape: str):
        self.old, self.new, self.t_start, self.blend_time = old, new, t_start, blend_time
        self.shape = SHAPES[shape][0]
        self._t, self._elapsed = t_start, 0.0

    def weight(self, t: float) -> float:
        """s at time t; time counts only where it advances (a step back neither undoes nor
        stalls)."""
        if t > self._t:
            self._elapsed += t - self._t
            self._t = t
        elif t < self._t:
            self._t = t
        return self.shape(min(max(self._elapsed / self.blend_time, 0.0), 1.0))

    def chain(self) -> list:
        """This blend and those it blends out of (their clocks are its state)."""
        return [self, *(self.old.chain() if isinstance(self.old, _Blend) else [])]

    def laws(self) -> list:
        old = self.old.laws() if isinstance(self.old, _Blend) else [self.old]
        return [*old, self.new]

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        s = self.weight(t)
        return ((1.0 - s) * self.old.compute(t, q, v, q_d, v_d, a_d)
                + s * self.new.compute(t, q, v, q_d, v_d, a_d))


class BumplessSwitch:
    """Runs `law`; `switch_to` blends into another (docs/math.md section 14)."""

    def __init__(self, law, blend_time: float = 0.05, shape: str = "linear"):
        if not blend_time > 0.0:
            raise TorqueControlError(f"blend_time: must be > 0 s, got {blend_time}")
        if shape not in SHAPES:
            raise TorqueControlError(f"unknown blend shape {shape!r}; use {', '.join(SHAPES)}")
        self.law, self.blend_time, self.shape = law, blend_time, shape
        self.max_slope = SHAPES[shape][1]
        self._blend: _Blend | None = None
        self._t = 0.0

    @property
    def blending(self) -> bool:
        return self._blend is not None

    def switch_to(self, new_law, t: float | None = None) -> None:
        """Blend from now (default: the time of the last compute) into `new_law`."""
        t = self._t if t is None else t
        if (hasattr(new_law, "pi_hat") and hasattr(self.law, "pi_hat")
                and np.all(np.isfinite(self.law.pi_hat))):
            new_law.pi_hat = self.law.pi_hat
        outgoing = self._blend if self._blend is not None else self.law
        self._blend = _Blend(outgoing, new_law, t, self.blend_time, self.shape)
        self.law = new_law

    def get_state(self) -> tuple:
        """The active law, the blend's clocks and every running law's state, copied (for
        `set_state`, also after a `switch_to` since)."""
        chain = [] if self._blend is None else self._blend.chain()
        return (self.law, self._blend, self._t, self.blend_time,
                tuple((b, b._t, b._elapsed) for b in chain),
                tuple((law, law.get_state()) for law in self.laws()))

    def set_state(self, state: tuple) -> None:
        self.law, self._blend, self._t, self.blend_time, clocks, laws = state
        for blend, t, elapsed in clocks:
            blend._t, blend._elapsed = t, elapsed
        for law, law_state in laws:
            law.set_state(law_state)

    def compute(self, t, q, v, q_d, v_d, a_d) -> np.ndarray:
        self._t = t
        if self._blend is None:
            return self.law.compute(t, q, v, q_d, v_d, a_d)
        tau = self._blend.compute(t, q, v, q_d, v_d, a_d)
        if self._blend.weight(t) >= 1.0:
            self._blend = None
        return tau

    def laws(self) -> list:
        """Every law computing now: the active one and, during a blend, those blended out."""
        return [self.law] if self._blend is None else self._blend.laws()

    def state(self) -> dict:
        weight = 1.0 if self._blend is None else self._blend.weight(self._t)
        return {**self.law.state(), "blend_weight": weight}
