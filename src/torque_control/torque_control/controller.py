"""The controller, one step per state, without ROS: what the `controller` node and the offline
replay both run (docs/math.md section 16). Settings {name: value} are validated as a whole
(`validated_settings.controller_settings`); a missing one takes its default (the gains
designed from the model), except `torque_limits`.

    c = Controller(model, values)
    c.set_trajectory(sampled, start_ns)  # 0 or None: it starts at the next state
    tau = c.compute(stamp_ns, q, v)      # sample at (stamp - start) 1e-9 s, law at stamp 1e-9 s
    c.apply({"controller_type": "passivity"})  # all or nothing; blends in from the next step"""

from __future__ import annotations

from dataclasses import dataclass
from operator import le

import numpy as np

from .blend import BumplessSwitch
from .design import default_values
from .errors import TorqueControlError
from .gain_limits import GainLimits
from .laws import gains_class, law_names, make_law
from .laws.base import copied
from .state_guard import EstimateWatch, StateGuard, default_margin
from .torque_qp import TorqueQP
from .validated_settings import ControllerSettings, controller_settings, qp_metric

EVENTS = ("rejected states", "estimate resets", "law failures", "clipped", "rate limited",
          "clock restarts")


def _finite(x: np.ndarray) -> bool:
    """Every element finite (one pass over a Python float sum; elementwise only if it is not)."""
    total = sum(x.tolist())
    return total - total == 0.0 or bool(np.all(np.isfinite(x)))


# Controller attributes a step or `apply` may rebind or change (held by value in a snapshot).
_STATE = ("values", "settings", "qp", "guard", "last_event", "_last_tau", "_t_law",
          "_t_offset", "_new_clock", "trajectory", "start_ns", "reference", "saturated",
          "_state")


@dataclass(frozen=True)
class ControllerState:
    """`Controller.snapshot()`: copies, independent of later steps (see the module docs)."""

    attributes: dict
    events: dict
    event_reasons: dict
    switch: tuple
    qp: dict | None
    guard_last_ns: int | None
    estimates: tuple
    guard_chain: tuple | None = None   # the guard's candidates for a new clock


class Controller:
    """See the module docstring."""

    def __init__(self, model, values: dict, defaults: dict | None = None):
        """`defaults`: the gain values a missing one takes (default `design.default_values`)."""
        self.model, self.n = model, model.n
        gains = {k for k in values if k.split(".", 1)[0] in law_names()}
        complete = len(gains) == sum(len(gains_class(law).field_specs()) for law in law_names())
        if defaults is None and not complete:
            defaults = default_values(model)
        self.values = {**(defaults or {}), **values}
        self.gain_limits = GainLimits.from_model(model, 1e-3)
        self.settings = controller_settings(self.values, self.n, self.gain_limits)
        self.switch = BumplessSwitch(self._make_law(self.settings), self.settings.blend_time)
        self.qp = self._make_qp(self.settings)
        self.guard = self._make_guard(self.settings)
        self.estimates = EstimateWatch()
        self.events = dict.fromkeys(EVENTS, 0)  # totals, see the module docstring
        self.last_event = ""     # what the last event was, one line
        self.event_reasons = dict.fromkeys(EVENTS, "")  # the last one of each kind
        self._last_tau = None    # (t, tau) of the last command, for the rate limit
        self._t_law = None       # the law's time of the last step [s]
        self._t_offset = 0.0     # law time - state time [s]: 0 until a new clock starts
        self._new_clock = False  # a new trajectory: the next state may start a new clock
        self.trajectory = None   # SampledTrajectory being followed
        self.start_ns = None     # its start on the state clock; None: the next state
        self.reference = None    # (q_d, v_d, a_d) of the last step
        self.saturated = False   # the last step's torque before the QP exceeded the limits
        self._state = None       # (q, v) of the last step

    # --- settings -----------------------------------------------------------------------
    def validate(self, changes: dict) -> ControllerSettings:
        """The settings `changes` would give; raises with the reason if they are invalid or the law
        they make active cannot be built, so that `apply` cannot fail."""
        settings = controller_settings({**self.values, **changes}, self.n, self.gain_limits)
        self._make_law(settings)
        return settings

    def apply(self, changes: dict) -> bool:
        """Validate, then apply all of `changes` from the next step (nothing if invalid); a new law
        or new gains blend in. Returns whether a blend started."""
        values = {**self.values, **changes}
        settings = controller_settings(values, self.n, self.gain_limits)
        old, self.values, self.settings = self.settings, values, settings
        guard_state, self.guard = self.guard.get_state(), self._make_guard(settings)
        self.guard.set_state(guard_state)
        self.switch.blend_time = settings.blend_time
        law = settings.controller_type
        blend = law != old.controller_type or settings.gains[law] != old.gains[law]
        if settings.friction != old.friction:  # the model's friction: every law from now on
            for running in self.switch.laws():
                running.set_friction(settings.friction)
        if blend:
            self.switch.switch_to(self._make_law(settings))
        if (settings.qp_enabled, qp_metric(settings), settings.qp_solver) != (
                old.qp_enabled, qp_metric(old), old.qp_solver) or not np.array_equal(
                settings.torque_limits, old.torque_limits):
            self.qp = self._make_qp(settings)
        return blend

    def _make_law(self, settings: ControllerSettings):
        return make_law(settings.controller_type, self.model,
                        settings.gains[settings.controller_type], settings.friction)

    def _make_guard(self, settings: ControllerSettings) -> StateGuard:
        margin = (default_margin(self.model) if settings.position_margin is None
                  else settings.position_margin)
        return StateGuard(self.model, margin, settings.velocity_factor, settings.max_stamp_jump)

    def _make_qp(self, settings: ControllerSettings):
        if not settings.qp_enabled:
            return None
        return TorqueQP(self.model, qp_metric(settings), settings.qp_solver,
                        -settings.torque_limits, settings.torque_limits,
                        gradient=self._lyapunov_torque_gradient)

    def _lyapunov_torque_gradient(self) -> np.ndarray:
        """The active law's g (in a blend the incoming law's) for the lyapunov metric."""
        return self.switch.law.lyapunov_torque_gradient()

    # --- state ---------------------------------------------------------------------------
    def snapshot(self) -> ControllerState:
        """The whole state, copied (see the module docstring)."""
        attributes = {name: copied(getattr(self, name)) for name in _STATE}
        attributes["values"] = dict(self.values)
        return ControllerState(attributes, dict(self.events), dict(self.event_reasons),
                               self.switch.get_state(),
                               None if self.qp is None else self.qp.get_state(),
                               self.guard.last_ns, self.estimates.get_state(),
                               self.guard.chain)

    def restore(self, state: ControllerState) -> None:
        """Put back the state of `snapshot()` (the snapshot stays usable)."""
        for name, value in state.attributes.items():
            setattr(self, name, copied(value))
        self.values = dict(state.attributes["values"])
        self.events, self.event_reasons = dict(state.events), dict(state.event_reasons)
        self.switch.set_state(state.switch)
        if self.qp is not None:
            self.qp.set_state(state.qp)
        self.guard.set_state((state.guard_last_ns, state.guard_chain))
        self.estimates.set_state(state.estimates)

    # --- stepping -----------------------------------------------------------------------
    def set_trajectory(self, trajectory, start_ns: int | None = None) -> None:
        """Follow `trajectory` (SampledTrajectory) from `start_ns` on the state clock (0/None:
        next)."""
        self.trajectory, self.start_ns = trajectory, (start_ns or None)
        self.restart_clock()  # a new trajectory may come with a new state clock

    def restart_clock(self) -> None:
        """The next state may start a new state clock (a new trajectory, a pause in stepping);
        trajectory, laws, estimates and the rate limit's memory stay (docs/math.md section 16)."""
        self.guard.restart_clock()
        self._new_clock = True

    def compute(self, stamp_ns: int, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The torque [N m] for the state (q, v) stamped `stamp_ns`, finite and within the limits.
        Raises StateRejected for an implausible state (nothing changed), TorqueControlError when no
        trajectory is set."""
        if self.trajectory is None:
            raise TorqueControlError("no trajectory to follow")
        guard = self.guard
        last_ns = guard.last_ns
        try:
            new_time_base = guard.check(stamp_ns, q, v)
        except TorqueControlError as exc:
            self._event("rejected states", str(exc))
            raise
        if new_time_base:
            self._new_time_base(last_ns, stamp_ns)
        if self.start_ns is None:
            self.start_ns = stamp_ns
        self._state = (q, v)
        self.reference = self.trajectory.sample((stamp_ns - self.start_ns) * 1e-9)
        t = self._law_time(stamp_ns, new_time_base)
        tau = self._law_torque(t, q, v)
        settings = self.settings
        # |tau| <= limits on Python floats (finite too: NaN fails it): one pass where the
        # torque is within them, the exact test (NaN is not saturation) where it is not
        within = all(map(le, map(abs, tau.tolist()), settings.limit_list))
        self.saturated = not within and bool(np.any(np.abs(tau) > settings.torque_limits))
        if self.qp is not None:
            tau, within = self.qp.solve(q, tau), False
        tau = self._last_stage(t, tau, within)
        for law in self.switch.laws():  # what is sent, as the plant applies it (limits)
            law.observe_applied(tau)
        return tau

    def _new_time_base(self, last_ns: int | None, stamp_ns: int) -> None:
        """A new clock at `stamp_ns`: the trajectory's time goes on by one control period."""
        period_ns = round(self.settings.control_period * 1e9)
        if self.start_ns is not None and last_ns is not None:
            self.start_ns += stamp_ns - last_ns - period_ns
        self._event("clock restarts", f"new state clock accepted after "
                    f"{self.guard.recovery_states} consistent states: stamp "
                    f"{'-' if last_ns is None else f'{last_ns * 1e-9:.6f}'} s -> "
                    f"{stamp_ns * 1e-9:.6f} s; laws and trajectory go on by one control "
                    "period")

    def _law_time(self, stamp_ns: int, new_time_base: bool = False) -> float:
        """stamp 1e-9 s, shifted after a new clock to go on by one control period."""
        t = stamp_ns * 1e-9 + self._t_offset
        if (self._new_clock or new_time_base) and self._t_law is not None and (
                new_time_base or not 0.0 < t - self._t_law <= self.settings.max_stamp_jump):
            self._t_offset += self._t_law + self.settings.control_period - t
            t = stamp_ns * 1e-9 + self._t_offset
        self._new_clock = False
        self._t_law = t
        return t

    def _law_torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The law's torque, with every running estimate checked after the update."""
        tau = self._try_law(t, q, v)
        if self._check_estimates() or tau is None:
            tau = self._try_law(t, q, v)  # once more from the good estimates (dt = 0)
            self._check_estimates()
        if tau is None:
            self._event("law failures", f"{self.settings.controller_type} gave no finite "
                        "torque: g(q) commanded for this step")
            tau = self.model.gravity(q)
        return tau

    def _try_law(self, t, q, v):
        try:
            tau = self.switch.compute(t, q, v, *self.reference)
        except np.linalg.LinAlgError:  # e.g. a singular estimated mass matrix
            return None
        return tau if _finite(tau) else None

    def _check_estimates(self) -> bool:
        laws = self.switch.laws()
        check = self.estimates.check
        reset = [law.name for law in laws if check(law)]
        self.estimates.forget(laws)
        if reset:
            self._event("estimate resets", f"{', '.join(reset)}: non-finite or out-of-box "
                        "estimate put back to the last good one")
        return bool(reset)

    def _last_stage(self, t: float, tau: np.ndarray, within: bool = False) -> np.ndarray:
        """Rate limit (if on) then the clip to the torque limits: what goes on the wire.
        `within`: tau is known to be within the limits (the clip's test is then done)."""
        settings = self.settings
        if self._last_tau is not None and settings.rate_limited:
            t_last, last = self._last_tau
            step = settings.torque_rate_limit * max(t - t_last, 0.0)
            limited = np.clip(tau, last - step, last + step)
            if np.any(limited != tau):
                self._event("rate limited", "torque rate limited to torque_rate_limit")
                within = False
            tau = limited
        limits = settings.torque_limits
        if not within and (np.abs(tau) > limits).any():
            self._event("clipped", "torque clipped to torque_limits")
            tau = np.clip(tau, -limits, limits)
        self._last_tau = (t, tau.copy())
        return tau

    def _event(self, name: str, what: str) -> None:
        self.events[name] += 1
        self.last_event = self.event_reasons[name] = what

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
