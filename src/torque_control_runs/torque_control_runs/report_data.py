"""What a run's report takes from its recording (ROS-free), in one streaming pass:
`read_run(path)` -> `RunData`, exact tracking figures over every step (`Figures`), plot
series decimated (`decimate`), the states as received and the controller's diagnostics
(`Messages`, a route of the same pass). Memory is flat in the run's length.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import partial

import numpy as np

from torque_control.errors import TorqueControlError

from . import offline_replay
from .contract import DIAGNOSTICS_TOPIC, STATE_TOPIC, stamp_ns
from .decimate import Decimated
from .mcap_reader import McapRun

_SATURATION_TOL = 1e-6  # [N m]


@dataclass
class RunData:
    """What the plots and the summary need, read as the file streams: exact figures over
    every step, plot series `decimate`d (flat memory in the run's length)."""
    recording: offline_replay.Recording
    run: McapRun
    t: np.ndarray          # (K,) stamps of the answered states [s] (plot series)
    q: np.ndarray
    q_d: np.ndarray
    tau: np.ndarray        # commanded
    pi_hat: np.ndarray     # (K, p) recorded estimates at those steps (empty: not adaptive)
    limits: np.ndarray     # (n,) symmetric torque limits [N m]
    stamps_ns: np.ndarray        # recorded state stamps (plot series)
    state_log_ns: np.ndarray     # and their receipt (log) time
    period_counts: np.ndarray    # histogram of the intervals between states as received
    compute_ms: np.ndarray       # (P, 3): log time [s], mean, max compute time per status
    diagnostics: dict      # last status: key -> value
    missed_states: int     # gaps in the state stamps (more than 1.5 nominal periods)
    counts: dict           # messages per topic
    figures: dict          # exact, over every step: see `Figures`


PERIOD_BINS_MS = np.logspace(-3, 4, 141)  # intervals between received states [ms]


class Figures:
    """Exact tracking figures, accumulated in blocks of BLOCK steps (numpy over a block)."""

    BLOCK = 4096

    def __init__(self, n: int, limits: np.ndarray):
        self.limits = limits
        self.steps = 0
        self.sum_e2 = np.zeros(n)
        self.max_e = np.zeros(n)
        self.max_tau = np.zeros(n)
        self.saturated = np.zeros(n, dtype=int)
        self.any_saturated = 0
        self.sum_norm2 = 0.0
        self.max_norm = 0.0
        self.first_t = self.last_t = None
        self._e, self._tau = [], []

    def add(self, t: float, e: np.ndarray, tau: np.ndarray) -> None:
        self.steps += 1
        self.first_t = t if self.first_t is None else self.first_t
        self.last_t = t
        self._e.append(e)
        self._tau.append(tau)
        if len(self._e) >= self.BLOCK:
            self._flush()

    def _flush(self) -> None:
        if not self._e:
            return
        e, tau = np.array(self._e), np.array(self._tau)
        self._e, self._tau = [], []
        self.sum_e2 += np.sum(e ** 2, axis=0)
        self.max_e = np.maximum(self.max_e, np.max(np.abs(e), axis=0))
        self.max_tau = np.maximum(self.max_tau, np.max(np.abs(tau), axis=0))
        sat = np.abs(tau) >= self.limits - _SATURATION_TOL
        self.saturated += np.sum(sat, axis=0)
        self.any_saturated += int(np.count_nonzero(np.any(sat, axis=1)))
        norm2 = np.einsum("ij,ij->i", e, e)
        self.sum_norm2 += float(np.sum(norm2))
        self.max_norm = max(self.max_norm, float(np.max(norm2)) ** 0.5)

    def summary(self) -> dict:
        self._flush()
        k = max(self.steps, 1)
        return {"steps": self.steps, "rms_e": np.sqrt(self.sum_e2 / k), "max_e": self.max_e,
                "max_tau": self.max_tau, "saturated": self.saturated,
                "any_saturated": self.any_saturated, "rms_norm": (self.sum_norm2 / k) ** 0.5,
                "max_norm": self.max_norm, "first_t": self.first_t or 0.0,
                "last_t": self.last_t or 0.0}


class Messages:
    """What the report takes from the messages themselves (states as received, the
    controller's diagnostics): a route (`McapRun.iter_routed`) for the same pass."""

    def __init__(self, nominal_ns: int):
        self.nominal = nominal_ns
        self.compute, self.diagnostics = [], {}
        self.states = Decimated()
        self.periods = np.zeros(PERIOD_BINS_MS.size - 1, dtype=int)
        self.previous = None  # (stamp, log time) of the last state
        self.missed = 0
        self.gaps_ms: list = []

    def __call__(self, topic: str, msg_type: str, installed: bool, decoder):
        if topic == STATE_TOPIC:
            return partial(self._state, installed, decoder)
        if topic == DIAGNOSTICS_TOPIC:
            return partial(self._diagnostics, decoder)
        return None

    def _state(self, installed, decoder, sequence, log_time, publish_time, data) -> None:
        stamp = _state_stamp(installed, decoder, data)
        previous = self.previous
        if previous is not None and stamp <= previous[0]:
            return  # a re-sent state
        if previous is not None:
            self.missed += max(int(round((stamp - previous[0]) / self.nominal)) - 1, 0)
            self.gaps_ms.append((log_time - previous[1]) * 1e-6)
            if len(self.gaps_ms) >= 10000:
                self._histogram()
        self.previous = (stamp, log_time)
        self.states.append((stamp, log_time))

    def _diagnostics(self, decoder, sequence, log_time, publish_time, data) -> None:
        for status in decoder(data).status:
            values = {kv.key: kv.value for kv in status.values}
            self.diagnostics.update(values)
            if "loop time max [ms]" in values:
                self.compute.append((log_time * 1e-9, float(values["loop time mean [ms]"]),
                                     float(values["loop time max [ms]"])))

    def _histogram(self) -> None:
        self.periods += np.histogram(self.gaps_ms, PERIOD_BINS_MS)[0]
        self.gaps_ms = []

    def done(self):
        self._histogram()
        return self


def _state_stamp(installed: bool, decoder, data: bytes) -> int:
    """A recorded state's stamp [ns] (its first 8 bytes after the CDR header)."""
    if installed and len(data) >= 12 and data[:2] in (b"\x00\x01", b"\x00\x03"):
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        return sec * 1_000_000_000 + nanosec
    return stamp_ns(decoder(data).header.stamp)



def read_run(path: str) -> RunData:
    recording = offline_replay.load(path)
    run = McapRun(path, stream=True)
    n = recording.model.n
    limits = offline_replay.torque_limits(recording.parameters, recording.model)
    figures, series = Figures(n, limits), Decimated()
    messages = Messages(recording.period_ns)

    def steps(source):
        for s in source:  # lost parts: located by the replay, not plotted
            if s.q is not None and s.tau is not None and s.reference is not None:
                t = s.stamp_ns * 1e-9
                figures.add(t, s.reference[0] - s.q, s.tau)
                series.append((t, s.q, s.reference[0], s.tau, s))  # estimate decoded if kept
            yield s

    for _ in steps(recording.iter_steps(observe=messages)):
        pass
    run.truncated = recording.truncated
    if not figures.steps:
        raise TorqueControlError(f"{path}: no command recorded")
    messages.done()
    estimates = [row[4].estimate for row in series.rows]
    known = [e for e in estimates if e is not None]
    adaptive = bool(known) and len({e.size for e in known}) == 1
    if adaptive:  # a step given out before its estimate came (the first): the next one's
        fill = known[0]
        for k in range(len(estimates)):
            fill = estimates[k] = estimates[k] if estimates[k] is not None else fill
    data = RunData(recording, run, series.column(0), series.column(1, n),
                   series.column(2, n), series.column(3, n),
                   np.array(estimates) if adaptive else np.zeros((0, 0)), limits,
                   np.array([r[0] for r in messages.states.rows], dtype=np.int64),
                   np.array([r[1] for r in messages.states.rows], dtype=np.int64),
                   messages.periods, np.array(messages.compute).reshape(-1, 3),
                   messages.diagnostics, messages.missed,
                   recording.counts, figures.summary())
    return data

