"""Plausibility of the controller's inputs and of its adaptive estimates (no ROS).

`StateGuard.check(stamp_ns, q, v)` raises `StateRejected` (one line naming the check) for a
non-finite q or v, q beyond the limits + margin, |v| > velocity_factor x the limit, a stamp
< 0, not after the last accepted one or more than max_stamp_jump [s] after it; a rejected
state changes nothing. `recovery_states` consecutive states refused only for their stamps,
consistent among themselves, are taken as a new clock (`check` returns True).
`EstimateWatch.check(law)` puts back an adaptive law's last finite, in-box pi^."""

from __future__ import annotations

from operator import is_, le

import numpy as np

from .errors import TorqueControlError

DEFAULT_MARGIN_FRACTION = 0.1   # of each joint's position range
DEFAULT_VELOCITY_FACTOR = 2.0   # times the velocity limit
# [s]: longer than any gap the state watchdog lets pass, short enough that no law's
# integrator takes a step of more than 1 s
DEFAULT_MAX_STAMP_JUMP = 1.0
RECOVERY_STATES = 5             # candidates on a new clock before it is accepted
BOX_TOLERANCE = 1e-9            # relative, for rounding in the projection
_FLOAT = np.dtype(float)


class StateRejected(TorqueControlError):
    """A state that fails a plausibility check; the message names the check."""


def default_margin(model) -> np.ndarray:
    """[rad or m] per joint: DEFAULT_MARGIN_FRACTION of the joint's position range."""
    return DEFAULT_MARGIN_FRACTION * (model.limits.upper - model.limits.lower)


class StateGuard:
    """`margin` (n,) [rad or m], `velocity_factor`, `max_stamp_jump` [s]; see the module."""

    def __init__(self, model, margin: np.ndarray, velocity_factor: float,
                 max_stamp_jump: float, recovery_states: int = RECOVERY_STATES):
        self.joint_names = model.joint_names
        self.lower = model.limits.lower - margin
        self.upper = model.limits.upper + margin
        self.v_max = velocity_factor * model.limits.velocity
        # The bounds as Python floats: for a float (n,) state three map() passes over them
        # cost less than the numpy calls (the same comparisons, so the same verdict)
        self._shape, self._bounds = self.lower.shape, (
            self.lower.tolist(), self.upper.tolist(), self.v_max.tolist())
        self.max_jump_ns = int(round(max_stamp_jump * 1e9))
        self.recovery_states = int(recovery_states)
        self.last_ns: int | None = None   # stamp of the last accepted state
        self.chain: tuple[int, int] | None = None  # (newest stamp, count) of the candidates

    def restart_clock(self) -> None:  # forget the last stamp (a plant restarted)
        self.last_ns, self.chain = None, None

    def accept_new_clock(self, stamp_ns: int) -> bool:
        """Take `stamp_ns` as a new clock at its next check (a replay); False if no clock
        problem."""
        if stamp_ns < 0 or stamp_ns == self.last_ns or self._clock_problem(stamp_ns) is None:
            return False
        self.chain = (stamp_ns, self.recovery_states - 1)
        return True

    def get_state(self) -> tuple:
        return self.last_ns, self.chain

    def set_state(self, state: tuple) -> None:
        self.last_ns, self.chain = state

    def _clock_problem(self, stamp_ns: int) -> str | None:
        last = self.last_ns
        if last is not None and stamp_ns <= last:
            return (f"state stamp {stamp_ns * 1e-9:.9f} s does not advance (last "
                    f"{last * 1e-9:.9f} s)")
        if last is not None and stamp_ns - last > self.max_jump_ns:
            return (f"state stamp jumps {(stamp_ns - last) * 1e-9:.6g} s ahead "
                    f"(max_stamp_jump {self.max_jump_ns * 1e-9:g} s)")
        return None

    def check(self, stamp_ns: int, q: np.ndarray, v: np.ndarray) -> bool:
        """Raise StateRejected, or accept the state; True when it starts a new time base."""
        if stamp_ns < 0:
            self.chain = None
            raise StateRejected(f"state stamp {stamp_ns * 1e-9:.9f} s is negative")
        # One pass for the plausible case (NaN fails every comparison), the reason after;
        # the limits also refuse an absurd finite value (Y(q, v) of 1e308 is not finite).
        if not self._plausible(q, v):
            self.chain = None
            self._raise_implausible(q, v)
        last = self.last_ns
        if last is not None and last < stamp_ns <= last + self.max_jump_ns:
            self.last_ns, self.chain = stamp_ns, None  # the common case: no clock problem
            return False
        problem = self._clock_problem(stamp_ns)
        if problem is None:
            self.last_ns, self.chain = stamp_ns, None
            return False
        if stamp_ns == self.last_ns:
            # the last accepted one again: never answered twice, so never a new clock
            raise StateRejected(problem)
        # repeated stamps count (the lockstep plant re-sends its unanswered state every
        # 0.05 s); while the old clock is alive (a hostile stamp between its states) it stays
        newest, count = self.chain or (None, 0)
        count = count + 1 if newest is not None and 0 <= stamp_ns - newest <= (
            self.max_jump_ns) else 1
        if count < self.recovery_states:
            self.chain = (stamp_ns, count)
            raise StateRejected(f"{problem}; {count} of {self.recovery_states} states on "
                                "a new clock")
        self.last_ns, self.chain = stamp_ns, None
        return True

    def _plausible(self, q, v) -> bool:
        """lower <= q <= upper and |v| <= v_max, every joint (False for NaN)."""
        if (type(q) is np.ndarray and type(v) is np.ndarray and q.dtype == _FLOAT
                and v.dtype == _FLOAT and q.shape == self._shape == v.shape):
            lower, upper, v_max = self._bounds
            q = q.tolist()
            return (all(map(le, lower, q)) and all(map(le, q, upper))
                    and all(map(le, map(abs, v.tolist()), v_max)))
        return bool((self.lower <= q).all() and (q <= self.upper).all() and (
            np.abs(v) <= self.v_max).all())  # any other input as numpy takes it

    def _raise_implausible(self, q: np.ndarray, v: np.ndarray) -> None:
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise StateRejected("state has a non-finite position or velocity")
        outside = (q < self.lower) | (q > self.upper)
        if np.any(outside):
            j = int(np.argmax(outside))
            raise StateRejected(f"state position {self.joint_names[j]} = {q[j]:.6g} is outside "
                                f"[{self.lower[j]:.6g}, {self.upper[j]:.6g}] (limits + margin)")
        j = int(np.argmax(np.abs(v) > self.v_max))
        raise StateRejected(f"state velocity {self.joint_names[j]} = {v[j]:.6g} exceeds "
                            f"{self.v_max[j]:.6g} (velocity_factor x the limit)")


def widened_box(estimate) -> tuple[np.ndarray, np.ndarray]:
    """[lower, upper] of the estimate widened by the rounding of the projection."""
    slack = BOX_TOLERANCE * (1.0 + np.abs(estimate.lower) + np.abs(estimate.upper))
    return estimate.lower - slack, estimate.upper + slack


def estimate_ok(estimate, box=None) -> bool:
    """pi^ finite and inside [lower, upper] up to rounding (NaN fails the comparisons)."""
    lo, hi = widened_box(estimate) if box is None else box
    pi = estimate.pi_hat
    above, below = lo <= pi, pi <= hi
    # counting the true ones costs less than two `all` reductions
    return np.count_nonzero(above) + np.count_nonzero(below) == above.size + below.size


class EstimateWatch:
    """The last good pi^ of each running adaptive law (by identity: a deep copy has its own)."""

    def __init__(self):
        self._entries: list[list] = []  # [law, last good pi^, (lower, upper), widened box]
        self.resets = 0                 # estimates put back, in total

    def _entry(self, law, estimate) -> list:
        for entry in self._entries:
            if entry[0] is law:
                break
        else:
            entry = [law, None, None, None]
            self._entries.append(entry)
        lower, upper = estimate.lower, estimate.upper
        if entry[2] is None or entry[2][0] is not lower or entry[2][1] is not upper:
            entry[2], entry[3] = (lower, upper), widened_box(estimate)  # gains changed
        return entry

    def get_state(self) -> tuple:
        """The entries (each last good pi^ copied) and the count."""
        return tuple((law, None if good is None else good.copy(), box, widened)
                     for law, good, box, widened in self._entries), self.resets

    def set_state(self, state: tuple) -> None:
        entries, self.resets = state
        self._entries = [[law, None if good is None else good.copy(), box, widened]
                         for law, good, box, widened in entries]

    def check(self, law) -> bool:
        """Keep `law`'s pi^ if good, else put back the last good one (else its nominal pi). Returns
        whether it had to; no-op if not adaptive."""
        estimate = getattr(law, "estimate", None)
        if estimate is None:
            return False
        entry = self._entry(law, estimate)
        if estimate_ok(estimate, entry[3]):
            if entry[1] is None:
                entry[1] = estimate.pi_hat.copy()
            else:
                entry[1][:] = estimate.pi_hat
            return False
        law.pi_hat = estimate.pi_0 if entry[1] is None else entry[1]  # projected by the law
        estimate.stop_rate()  # a non-finite rate would spoil the next Euler step again
        self.resets += 1
        return True

    def forget(self, keep) -> None:
        """Drop the entries of laws no longer running (`keep`: those that are)."""
        entries = self._entries
        if len(entries) == len(keep) and all(map(is_, [e[0] for e in entries], keep)):
            return  # the same laws in the same order (every step but the end of a blend)
        self._entries = [e for e in entries if any(e[0] is law for law in keep)]
