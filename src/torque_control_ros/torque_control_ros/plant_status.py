"""The plant's own schedule, measured by the plant (realtime mode), and its 1 Hz
`/diagnostics` status (the lockstep share of a loop step: `critical_path`).

Step k of the realtime schedule is due at t_0 + k dt (wall, monotonic). Per step:
- its lateness: when it starts minus when it was due (the schedule's jitter);
- a deadline miss: its state is published after t_0 + (k + 1) dt, when the next step is
  due (a step skipped by a schedule restart counts as missed as well);
- the real-time factor: sim time stepped / wall time (1 while the plant keeps its period;
  below 1 where it falls behind, as Gazebo reports it).
Lateness goes into a fixed histogram (10 us bins up to 50 ms; no per-step allocation), so
the whole run's percentiles are exact to a bin; the status carries the period's and the
run's figures.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

STATUS_NAME = "torque_control: plant"
BIN_US = 10.0
BINS = 5000  # 50 ms; later is counted in the last bin
MISS_WARN = 0.01  # a period with more misses than this share of its steps is WARN


class Lateness:
    """Histogram of lateness [s] (10 us bins) with its maximum."""

    def __init__(self):
        self.counts = np.zeros(BINS, dtype=np.int64)
        self.max = 0.0
        self.n = 0

    def add(self, late: float) -> None:
        late = max(late, 0.0)
        self.counts[min(int(late * 1e6 / BIN_US), BINS - 1)] += 1
        self.max = max(self.max, late)
        self.n += 1

    def percentile_us(self, p: float) -> float:
        """The upper edge of the bin holding the p-th percentile [us] (0 when empty)."""
        if not self.n:
            return 0.0
        k = int(np.searchsorted(np.cumsum(self.counts), np.ceil(self.n * p / 100.0)))
        if k >= BINS - 1:  # the overflow bin: its upper edge is the maximum
            return self.max * 1e6
        return min((k + 1) * BIN_US, self.max * 1e6)

    def reset(self) -> None:
        self.counts[:] = 0
        self.max, self.n = 0.0, 0


class Schedule:
    """Counts of the realtime schedule: steps, misses, lateness (run and status period)."""

    def __init__(self, dt: float):
        self.dt = dt
        self.steps = self.misses = self.skipped = 0
        self._steps = self._misses = 0
        self.run, self.period = Lateness(), Lateness()
        self._start = self._period_start = None  # wall (monotonic) of the first step, period

    def step(self, started_late: float, done_late: float) -> None:
        """One step: started `started_late` [s] after it was due, its state published
        `done_late` [s] after it was due."""
        if self._start is None:
            self._start = self._period_start = time.monotonic()
        self.steps += 1
        self._steps += 1
        missed = done_late > self.dt
        self.misses += missed
        self._misses += missed
        self.run.add(started_late)
        self.period.add(started_late)

    def restart(self, skipped: int) -> None:
        """The schedule restarted `skipped` steps later: each of them missed."""
        self.skipped += skipped
        self.misses += skipped
        self._misses += skipped

    def miss_percent(self) -> float:
        return 100.0 * self.misses / max(self.steps + self.skipped, 1)

    def real_time_factor(self, now: float | None = None) -> float:
        """sim time / wall time since the first step (nan before it)."""
        return self._factor(self.steps, self._start, now)

    def _factor(self, steps: int, since: float | None, now: float | None) -> float:
        if since is None:
            return float("nan")
        wall = (time.monotonic() if now is None else now) - since
        return steps * self.dt / wall if wall > 0.0 else float("nan")

    def values(self) -> tuple[dict, bool]:
        """(the status values, too many misses in the period); starts a new period."""
        now = time.monotonic()
        out = {
            "real-time factor (total)": f"{self.real_time_factor(now):.3f}",
            "real-time factor (period)":
                f"{self._factor(self._steps, self._period_start, now):.3f}",
            "deadline misses (period)": self._misses,
            "deadline misses (total)": self.misses,
            "deadline misses [%] (total)": f"{self.miss_percent():.3f}",
            "steps skipped by a schedule restart (total)": self.skipped,
            "start lateness p50 [us] (total)": f"{self.run.percentile_us(50):.0f}",
            "start lateness p99 [us] (total)": f"{self.run.percentile_us(99):.0f}",
            "start lateness max [us] (total)": f"{self.run.max * 1e6:.0f}",
            "start lateness p99 [us] (period)": f"{self.period.percentile_us(99):.0f}",
            "start lateness max [us] (period)": f"{self.period.max * 1e6:.0f}",
        }
        bad = self._misses > MISS_WARN * max(self._steps, 1)
        self._steps = self._misses = 0
        self._period_start = now if self._start is not None else None
        self.period.reset()
        return out, bad


def status(stamp, hardware_id: str, message: str, level: int, values: dict) -> DiagnosticArray:
    st = DiagnosticStatus(level=level, name=STATUS_NAME, message=message,
                          hardware_id=hardware_id,
                          values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    return DiagnosticArray(header=Header(stamp=stamp), status=[st])
