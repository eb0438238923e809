"""The offline replay's figures (ROS-free): `ReplayResult` accumulates |replayed - recorded|
torque per joint over the exactly replayed `Segment`s, step by step in blocks (flat memory),
and gives the verdict against a tolerance; `table` prints per-joint figures as markdown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .decimate import Decimated
from .step_stream import Step

DEFAULT_TOLERANCE = 1e-9  # [N m]


@dataclass
class Segment:
    """Steps replayed from one start (the file's, or the step after a gap)."""
    start_t: float
    end_t: float
    steps: int = 0
    exact: bool = True
    why: str = ""             # how it was restarted, or why it cannot be exact
    deviation: float = 0.0    # max |replayed - recorded| over it [N m]


class ReplayResult:
    """The replay's figures, accumulated step by step (flat memory); with `keep` also the
    series (t, tau, tau_recorded, signals) for plots, `decimate.Decimated` (every step of a
    run of up to PLOT_POINTS steps, evenly thinned beyond)."""

    BLOCK = 4096  # steps compared at once (numpy over a block, in step order)

    def __init__(self, joint_names, keep: bool, tolerance: float | None):
        n = len(joint_names)
        self.joint_names = tuple(joint_names)
        self.keep, self.tolerance = keep, tolerance
        self._exact_deviation = np.zeros(n)   # max over the exactly replayed segments
        self._reference_deviation = np.zeros(n)
        self._compared = self._over = 0
        self.uncompared = 0
        self._first_over_t = None
        self._worst = (0.0, 0.0, 0, 0.0, 0.0)  # |diff|, t, joint, replayed, recorded
        self.segments: list[Segment] = []
        self._sum_squares = np.zeros(n)       # of tau - tau_recorded over the exact steps
        self._series = Decimated()            # (t, tau, tau_recorded, law state)
        # The block to compare, filled in place (no per-step arrays): t, tau, recorded;
        # the runs of one segment and exactness in it, (first row, segment, exact)
        self._t, self._tau, self._recorded = (np.empty(self.BLOCK), np.empty((self.BLOCK, n)),
                                              np.empty((self.BLOCK, n)))
        self._rows, self._runs = 0, []
        # q_d replayed and recorded, to take the max of their difference
        self._q_d, self._q_d_recorded = np.empty((2, self.BLOCK, n))
        self._references = 0

    @classmethod
    def of_arrays(cls, joint_names, t, tau, tau_recorded, tolerance: float) -> "ReplayResult":
        """The figures of torques computed elsewhere (the live replay): (K,) stamps [s] and
        (K, n) torques [N m], all in one exact segment."""
        result = cls(joint_names, False, tolerance)
        t = np.asarray(t, dtype=float)
        if t.size:
            result.segments.append(Segment(float(t[0]), float(t[-1]), steps=t.size))
            result._compare(t, np.asarray(tau, dtype=float),
                            np.asarray(tau_recorded, dtype=float), result.segments[-1], True)
        return result

    def add(self, step: Step, tau: np.ndarray, desired: tuple, law_state) -> None:
        """One replayed step; `law_state()` gives the law's signals, asked for only where
        the plot series keeps the step. The comparison runs per block (`_flush`)."""
        t = step.stamp_ns * 1e-9
        segment = self.segments[-1]
        segment.steps += 1
        segment.end_t = t
        if step.reference is not None:
            k = self._references
            self._q_d[k], self._q_d_recorded[k] = desired[0], step.reference[0]
            self._references = k + 1
            if k + 1 == self.BLOCK:
                self._flush_references()
        if step.tau is None:
            self.uncompared += 1
            return
        k, runs = self._rows, self._runs
        if not runs or runs[-1][1] is not segment or runs[-1][2] != segment.exact:
            runs.append((k, segment, segment.exact))
        # copied in: a law may hand out its own buffer, reused at the next step
        self._t[k], self._tau[k], self._recorded[k] = t, tau, step.tau
        self._rows = k + 1
        if self.keep and self._series.due():  # copies, not views of the block
            self._series.append((t, self._tau[k].copy(), self._recorded[k].copy(),
                                 law_state()))
        elif self.keep:
            self._series.skip()
        if k + 1 >= self.BLOCK:
            self._flush()

    def _flush_references(self) -> None:
        k, self._references = self._references, 0
        if k:
            self._reference_deviation = np.maximum(self._reference_deviation, np.max(
                np.abs(self._q_d[:k] - self._q_d_recorded[:k]), axis=0))

    def _flush(self) -> None:
        self._flush_references()
        rows, runs = self._rows, self._runs
        self._rows, self._runs = 0, []
        for i, (start, segment, exact) in enumerate(runs):  # in step order
            end = runs[i + 1][0] if i + 1 < len(runs) else rows
            self._compare(self._t[start:end], self._tau[start:end],
                          self._recorded[start:end], segment, exact)

    def _compare(self, t: np.ndarray, tau: np.ndarray, recorded: np.ndarray,
                 segment: "Segment", exact: bool) -> None:
        """One run of rows (views of the block: only figures are kept)."""
        diff = np.abs(tau - recorded)
        worst = np.max(diff, axis=1)
        segment.deviation = max(segment.deviation, float(np.max(worst)))
        if not exact:
            return
        self._compared += len(t)
        self._exact_deviation = np.maximum(self._exact_deviation, np.max(diff, axis=0))
        self._sum_squares += np.sum(diff ** 2, axis=0)
        if self.tolerance is not None:
            over = worst > self.tolerance
            self._over += int(np.count_nonzero(over))
            if self._first_over_t is None and over.any():
                self._first_over_t = float(t[np.argmax(over)])
        k = int(np.argmax(worst))  # the first of equal maxima, as step by step
        if worst[k] > self._worst[0]:
            j = int(np.argmax(diff[k]))
            self._worst = (float(worst[k]), float(t[k]), j, float(tau[k, j]),
                           float(recorded[k, j]))

    def _flushed(self, name: str):
        self._flush()
        return getattr(self, name)

    compared = property(lambda self: self._flushed("_compared"))
    over = property(lambda self: self._flushed("_over"))
    first_over_t = property(lambda self: self._flushed("_first_over_t"))
    worst = property(lambda self: self._flushed("_worst"))
    exact_deviation = property(lambda self: self._flushed("_exact_deviation"))
    reference_deviation = property(lambda self: self._flushed("_reference_deviation"))
    sum_squares = property(lambda self: self._flushed("_sum_squares"))

    @property
    def deviation(self) -> np.ndarray:
        """max_k |tau - tau_recorded| per joint [N m], over the exactly replayed steps."""
        return self.exact_deviation

    @property
    def rms(self) -> np.ndarray:
        """RMS of tau - tau_recorded per joint over the exactly replayed steps [N m]."""
        return np.sqrt(self.sum_squares / max(self.compared, 1))

    @property
    def t(self) -> np.ndarray:
        return self._series.column(0)

    @property
    def tau(self) -> np.ndarray:
        return self._series.column(1, len(self.joint_names))

    @property
    def tau_recorded(self) -> np.ndarray:
        return self._series.column(2, len(self.joint_names))

    @property
    def signals(self) -> dict:
        """Signals present at every kept step as arrays (a law switch changes the set)."""
        rows = [row[3] for row in self._series.rows]
        names = set.intersection(*(set(r) for r in rows)) if rows else set()
        return {name: np.array([np.asarray(r[name], dtype=float) for r in rows])
                for name in sorted(names)}

    def verdict(self, tolerance: float) -> tuple[bool, str]:
        """(within tolerance, one readable line saying so or where and by how much not)."""
        worst, t, j, replayed, recorded = self.worst
        if worst <= tolerance:
            return True, (f"replay: OK: max deviation {worst:.3e} N m <= tolerance "
                          f"{tolerance:g} N m")
        return False, (f"replay: MISMATCH: {self.joint_names[j]} deviates by {worst:.3e} N m "
                       f"> tolerance {tolerance:g} N m; {self.over} of {self.compared} steps "
                       f"off, the first at t = {self.first_over_t:.3f} s; worst at "
                       f"t = {t:.3f} s: replayed {replayed:.9g}, recorded {recorded:.9g}")


def table(joint_names, columns: dict) -> str:
    """Markdown table: one row per joint, one column per (title: (n,) values)."""
    lines = ["| joint | " + " | ".join(columns) + " |", "|" + "---|" * (len(columns) + 1)]
    for i, name in enumerate(joint_names):
        lines.append(f"| {name} | " + " | ".join(f"{v[i]:.3e}" for v in columns.values())
                     + " |")
    return "\n".join(lines)
