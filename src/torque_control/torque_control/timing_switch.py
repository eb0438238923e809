"""A live change of a motion's timing without a jump in q_d (docs/math.md section 10).

A sent trajectory is a `Timed`: its points and the path time s(tau) [s] it is at, at its own
time tau [s]. `switch` builds the trajectory that replaces it while it runs: the old points
from `lead` before the elapsed time to `lead` after it (the head, unchanged), then the new
timing from the path point the old one reaches there (the tail, v = q'(s) sd and
a = q''(s) sd^2 + q'(s) sdd of the new timing). Stamped to start where its head does on the
state clock, it gives the controller the same q_d, v_d, a_d as the old one wherever within
the head it takes it, and q_d continuous at the switch (v_d jumps to the new path speed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import TorqueControlError
from .trajectories import SampledTrajectory, Trajectory


class Unscaled:
    """The motion's own timing: s = t over [0, duration]."""

    def __init__(self, duration: float):
        self.duration = float(duration)

    def path_state(self, t: float) -> tuple[float, float, float]:
        return min(max(float(t), 0.0), self.duration), 1.0, 0.0

    def time_at(self, s: float) -> float:
        return min(max(float(s), 0.0), self.duration)


@dataclass
class Timed:
    """A sent trajectory and the path time [s] it is at, at its own time tau [s]."""

    trajectory: SampledTrajectory
    path_time: Callable[[float], float]


def timed(sampled: SampledTrajectory, timing) -> Timed:
    """A motion sent whole with `timing` (`Unscaled` or a `time_scaling.Retimed`)."""
    return Timed(sampled, lambda tau: timing.path_state(tau)[0])


@dataclass
class Switched:
    """What `switch` returns: the new trajectory, and where it starts on the old one's time."""

    timed: Timed
    offset: float   # [s] of the old trajectory's time at the new one's start
    switch: float   # [s] of the new trajectory's time where the new timing takes over
    path_time: float  # [s] the path point of the switch


def switch(path: Trajectory, old: Timed, elapsed: float, new_timing, lead: float,
           dt: float) -> Switched:
    """The trajectory that continues `old` (at `elapsed` [s] of its time) on the path `path`
    (the motion, by its own time) with `new_timing` (`Unscaled` or `Retimed`): the old points
    within `lead` [s] of `elapsed`, then the new timing from the path point reached at
    elapsed + lead, sampled every `dt` [s] to its end.

    Raises:
        TorqueControlError: lead or dt not > 0.
    """
    if not (lead > 0.0 and dt > 0.0):
        raise TorqueControlError(f"timing switch: lead and dt must be > 0 s, got {lead}, {dt}")
    points = old.trajectory
    times = points.times
    first = _index_at(times, elapsed - lead)
    last = max(_index_at(times, elapsed + lead), first + 1) if times.size > 1 else first
    last = min(last, times.size - 1)
    switch_at = float(times[last])
    s = float(old.path_time(switch_at))
    start = float(new_timing.time_at(s))
    tail = start + np.arange(int(np.floor((new_timing.duration - start) / dt + 1e-9)) + 1) * dt
    if new_timing.duration - tail[-1] > 1e-3 * dt:
        tail = np.append(tail, new_timing.duration)
    if tail.size > 1:
        tail[-1] = new_timing.duration  # (one within 1e-3 dt of the end: it moves there)
    head = slice(first, last)
    offset = float(times[first])
    cut = switch_at - offset
    # The tail's times on whole nanoseconds, as a JointTrajectory carries them: the follower
    # then samples these very points.
    tail_times = np.round((cut + tail - start) * 1e9) / 1e9
    q, v, a = _sample(path, new_timing, start + tail_times - cut)
    spliced = SampledTrajectory(
        np.concatenate([times[head] - offset, tail_times]),
        np.vstack([points.positions[head], q]), np.vstack([points.velocities[head], v]),
        np.vstack([points.accelerations[head], a]))

    def path_time(tau: float) -> float:
        if tau < cut:
            return old.path_time(tau + offset)
        return new_timing.path_state(tau - cut + start)[0]

    return Switched(Timed(spliced, path_time), offset, cut, s)


def locate(trajectory: SampledTrajectory, q: np.ndarray, v: np.ndarray,
           atol: float = 1e-9) -> float | None:
    """The time tau [s] at which `trajectory` is at q [rad] with velocity v [rad/s] (within
    atol in q, 1e3 atol in v), or None: how a follower's reference tells where it is. The
    nearest points in (q, v), refined by Newton steps on q along v."""
    times, positions, velocities = (trajectory.times, trajectory.positions,
                                    trajectory.velocities)
    h = float(np.median(np.diff(times))) if times.size > 1 else 1.0
    distance = (np.sum((positions - q) ** 2, axis=1)
                + h * h * np.sum((velocities - v) ** 2, axis=1))
    for k in np.argsort(distance, kind="stable")[:3]:
        low, high = times[max(k - 1, 0)], times[min(k + 1, times.size - 1)]
        tau = float(times[k])
        for _ in range(8):
            at, speed, _ = trajectory.sample(tau)
            norm = float(speed @ speed)
            if norm < 1e-24:
                break
            tau = float(np.clip(tau + (q - at) @ speed / norm, low, high))
        at, speed, _ = trajectory.sample(tau)
        if np.allclose(at, q, rtol=0.0, atol=atol) and np.allclose(speed, v, rtol=0.0,
                                                                   atol=1e3 * atol):
            return tau
    return None


def _index_at(times: np.ndarray, t: float) -> int:
    """The last point at or before t (the first one before the start)."""
    return int(np.clip(np.searchsorted(times, t + 1e-12, side="right") - 1, 0, times.size - 1))


def _sample(path: Trajectory, timing, times) -> tuple[np.ndarray, ...]:
    """q(s), q' sd, q'' sd^2 + q' sdd at the times [s] of `timing`."""
    rows = []
    for t in times:
        s, sd, sdd = timing.path_state(t)
        q, dq, ddq = path.sample(s)
        rows.append((q, dq * sd, ddq * sd * sd + dq * sdd))
    return tuple(np.array(x) for x in zip(*rows))
