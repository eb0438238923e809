"""Report of a recorded run (ROS-free): PNG plots and a markdown summary.

Plots: desired vs actual per joint, tracking error, torques against their limits, parameter
estimates, the law's internal signals (boundary layer, Lyapunov function; from an offline
replay, which also checks the run), loop timing. The summary has RMS / max error per joint,
time in saturation, dropped / bad messages, solver fallbacks and the run's description.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from functools import partial
from multiprocessing import get_context

import numpy as np

from torque_control.errors import TorqueControlError

from . import offline_replay, run_info, steps_beside
from .contract import DIAGNOSTICS_TOPIC, STATE_TOPIC, stamp_ns
from .decimate import Decimated
from .mcap_reader import McapRun

_SATURATION_TOL = 1e-6  # [N m]
_SIGNAL_LABELS = {"V": "V (Lyapunov)", "BtPzeta_norm": "||B^T P zeta||", "rho": "rho (bound)",
                  "in_boundary_layer": "boundary layer", "blend_weight": "blend weight",
                  "dy_norm": "||dy||", "dpi_norm": "||dpi||", "Ytr_norm": "||Y^T r||"}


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
    figures: dict          # exact, over every step: see `_Figures`


PERIOD_BINS_MS = np.logspace(-3, 4, 141)  # intervals between received states [ms]


class _Figures:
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


class _Messages:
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


class _Beside:
    """The offline replay of the file in a child process (its own pass over the file) while
    this one reads the figures and draws: on two cores the report takes about the replay's
    time, not the sum. On one core the replay runs here, when its result is asked for."""

    def __init__(self, path: str):
        self.path, self.child = path, None
        if steps_beside.available():
            context = get_context("fork")  # the loaded modules and model come along
            self.pipe, end = context.Pipe(duplex=False)
            # not a daemon: the replay reads its steps in a child of its own (steps_beside)
            self.child = context.Process(target=_replay_into, args=(path, end, self.pipe))
            self.child.start()
            end.close()

    def result(self):
        """The child's ReplayResult (or None); an error of the child's is raised here."""
        if self.child is None:
            return _replayed(self.path)
        try:
            kind, value = self.pipe.recv()
        except EOFError:  # it died without a word (killed)
            raise TorqueControlError(f"{self.path}: the replay beside the report ended "
                                     f"with exit code {self.child.exitcode}") from None
        finally:
            self.pipe.close()
            self.child.join()
        if kind == "error":
            raise steps_beside.rebuilt(value)
        return value

    def stop(self) -> None:
        """The report failed: the replay is not waited for."""
        if self.child is not None and self.child.is_alive():
            self.child.terminate()
            self.child.join()


def _replay_into(path: str, pipe, parents_end) -> None:
    parents_end.close()  # so that a send fails once the parent is gone (steps_beside)
    try:
        message = ("result", _replayed(path))
    except BaseException as exc:  # handed to the parent, which raises it
        message = ("error", steps_beside.portable(exc))
    steps_beside.send_last(pipe, message)


def _replayed(path: str):
    """The replay of the file (its series kept for the plots); None where the file cannot
    be replayed (the figures are still reported)."""
    try:
        return offline_replay.replay(offline_replay.load(path, strict=False))
    except TorqueControlError:
        return None


def read(path: str, replay: bool = False):
    """The run's figures and plot series in one pass over the file; with `replay`, the
    offline replay of the file beside it (`_Beside`): (RunData, ReplayResult or None)."""
    beside = _Beside(path) if replay else None
    try:
        data = _read(path)
    except BaseException:
        if beside is not None:
            beside.stop()
        raise
    return data, (beside.result() if beside is not None else None)


def _read(path: str) -> RunData:
    recording = offline_replay.load(path, strict=False)
    run = McapRun(path, stream=True)
    n = recording.model.n
    limits = offline_replay.torque_limits(recording.parameters, recording.model)
    figures, series = _Figures(n, limits), Decimated()
    messages = _Messages(recording.period_ns)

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


# --- plots ------------------------------------------------------------------------------
def _pyplot():
    """matplotlib's pyplot on the Agg backend (files only, no display), imported when the
    first plot is drawn (a second of start-up the replay beside it does not wait for)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _short(name: str) -> str:
    return name.replace("lbr_iiwa_", "").replace("panda_", "")


def _per_joint_figure(data: RunData, title: str):
    n = data.recording.model.n
    fig, axes = _pyplot().subplots(n, 1, figsize=(10, 1.6 * n + 1), sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes[:, 0]


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    # fixed margins: matplotlib's tight_layout draws every figure twice (a third of the
    # report's plotting time); the labels here are short and of known size
    height = fig.get_figheight()
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.7 / height, top=1 - 0.7 / height,
                        hspace=0.45)
    fig.savefig(path, dpi=90)
    _pyplot().close(fig)
    return path


def plot_tracking(data: RunData, out_dir: str) -> str:
    fig, axes = _per_joint_figure(data, "Desired vs actual joint position")
    for i, ax in enumerate(axes):
        ax.plot(data.t, data.q_d[:, i], "--", color="tab:blue", label="desired q_d")
        ax.plot(data.t, data.q[:, i], color="tab:orange", label="actual q", linewidth=1)
        ax.set_ylabel(f"{_short(data.recording.model.joint_names[i])}\n[rad]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("t [s]")
    return _save(fig, out_dir, "tracking.png")


def plot_error(data: RunData, out_dir: str) -> str:
    e = data.q_d - data.q
    fig, (ax1, ax2) = _pyplot().subplots(2, 1, figsize=(10, 7), sharex=True)
    fig.suptitle("Tracking error e = q_d - q")
    for i, name in enumerate(data.recording.model.joint_names):
        ax1.plot(data.t, 1e3 * e[:, i], label=_short(name), linewidth=1)
    ax1.set_ylabel("e per joint [mrad]")
    ax1.legend(ncol=4, fontsize="small", loc="upper right")
    norm = np.linalg.norm(e, axis=1)
    floor = max(float(np.max(norm)) * 1e-4, 1e-12)  # four decades: the start is e = 0
    ax2.semilogy(data.t, np.maximum(norm, floor), color="k")
    ax2.set_ylim(bottom=floor)
    ax2.set_ylabel("||e|| [rad]")
    ax2.set_xlabel("t [s]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    return _save(fig, out_dir, "tracking_error.png")


def plot_torques(data: RunData, out_dir: str) -> str:
    fig, axes = _per_joint_figure(data, "Commanded torque and its limits")
    for i, ax in enumerate(axes):
        ax.plot(data.t, data.tau[:, i], color="tab:green", linewidth=1, label="command")
        peak, limit = max(np.max(np.abs(data.tau[:, i])), 1e-9), data.limits[i]
        if peak >= 0.3 * limit:  # near its limits: show them
            for sign in (1, -1):
                ax.axhline(sign * limit, color="tab:red", linestyle="--", linewidth=1)
            ax.set_ylim(-1.15 * max(peak, limit), 1.15 * max(peak, limit))
        else:  # far below: zoom on the torque, say where the limits are
            ax.set_ylim(-1.3 * peak, 1.3 * peak)
        ax.text(0.01, 0.92, f"limit +/-{limit:g} N m" + ("" if peak >= 0.3 * limit else
                                                          f" (peak {peak / limit:.0%})"),
                transform=ax.transAxes, fontsize="small", color="tab:red", va="top")
        ax.set_ylabel(f"{_short(data.recording.model.joint_names[i])}\n[N m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return _save(fig, out_dir, "torques.png")


def plot_estimates(data: RunData, out_dir: str) -> str | None:
    pi_hat = data.pi_hat
    if not pi_hat.size:
        return None
    t = data.t
    pi_0 = data.recording.model.pi
    fig, (ax1, ax2) = _pyplot().subplots(2, 1, figsize=(10, 7), sharex=True)
    fig.suptitle(f"Parameter estimates pi^ ({pi_hat.shape[1]} values)")
    for b in range(pi_hat.shape[1] // 10):
        ax1.plot(t, pi_hat[:len(t), 10 * b], label=f"body {b + 1}", linewidth=1)
    ax1.set_ylabel("estimated body mass [kg]")
    ax1.legend(ncol=4, fontsize="small", loc="upper right")
    if pi_0.size == pi_hat.shape[1]:
        ax2.plot(t, np.linalg.norm(pi_hat[:len(t)] - pi_0, axis=1), color="k")
        ax2.set_ylabel("||pi^ - pi_nominal||")
    ax2.set_xlabel("t [s]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    return _save(fig, out_dir, "parameter_estimates.png")


def plot_law_signals(data: RunData, result, out_dir: str) -> str | None:
    """Scalar signals of the law's state() (boundary layer, V, ...) from the replay."""
    signals = result.signals if result is not None else {}
    scalars = {k: v for k, v in signals.items() if v.ndim == 1}
    if not scalars:
        return None
    fig, axes = _pyplot().subplots(len(scalars), 1, figsize=(10, 1.8 * len(scalars) + 1),
                             sharex=True, squeeze=False)
    fig.suptitle("Internal signals of the law (offline replay)")
    t = result.t
    for ax, (name, values) in zip(axes[:, 0], scalars.items()):
        if name == "in_boundary_layer":
            ax.fill_between(t, values, step="post", alpha=0.4)
            ax.set_ylim(-0.1, 1.1)
            ax.set_yticks([0, 1], ["outside", "inside"])
        elif name == "V" and np.all(values > 0):
            ax.semilogy(t, values, linewidth=1)
        else:
            ax.plot(t, values, linewidth=1)
            ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_ylabel(_SIGNAL_LABELS.get(name, name))
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    return _save(fig, out_dir, "law_signals.png")


def plot_timing(data: RunData, out_dir: str) -> str:
    fig, (ax1, ax2, ax3) = _pyplot().subplots(3, 1, figsize=(10, 9))
    fig.suptitle("Loop timing")
    if data.stamps_ns.size:
        wall = (data.state_log_ns - data.state_log_ns[0]) * 1e-9
        sim = (data.stamps_ns - data.stamps_ns[0]) * 1e-9
        ax1.plot(wall, sim, color="tab:blue", label="sim time of the states")
        ax1.plot([0, max(wall[-1], 1e-9)], [0, max(wall[-1], 1e-9)], "--", color="grey",
                 label="real time")
        ax1.legend(loc="upper left", fontsize="small")
        if data.period_counts.any():
            edges = PERIOD_BINS_MS
            ax3.stairs(data.period_counts, edges, fill=True, color="tab:purple")
            ax3.set_xscale("log")
            ax3.set_yscale("log")
    ax1.set_xlabel("time of receipt by the recorder [s]  (log time; sim time for sim --record)")
    ax1.set_ylabel("sim time [s]")
    if len(data.compute_ms):
        t = data.compute_ms[:, 0] - data.compute_ms[0, 0]
        ax2.plot(t, data.compute_ms[:, 1], "o-", label="mean per status period")
        ax2.plot(t, data.compute_ms[:, 2], "s-", label="max per status period")
        ax2.legend(loc="upper right", fontsize="small")
    else:
        ax2.text(0.5, 0.5, "no controller diagnostics in this run", ha="center",
                 transform=ax2.transAxes)
    ax2.set_xlabel("t [s] (diagnostics, 1 Hz)")
    ax2.set_ylabel("controller compute [ms]")
    ax3.set_xlabel("interval between states as received [ms]")
    ax3.set_ylabel("states")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    return _save(fig, out_dir, "loop_timing.png")


# --- summary ----------------------------------------------------------------------------
def summary(data: RunData, result, plots: list[str]) -> str:
    model = data.recording.model
    p = data.recording.parameters
    f = data.figures
    dt = (f["last_t"] - f["first_t"]) / max(f["steps"] - 1, 1)
    described = data.run.metadata.get(run_info.RUN, {})
    versions = data.run.metadata.get(run_info.VERSIONS, {})
    lines = [f"# Run report: {os.path.basename(data.recording.path)}", "",
             f"- recorded by: {described.get('recorded_by', 'unknown')}",
             f"- controller: {p.get('controller_type')} on {p.get('robot')} "
             f"({model.n} joints), scenario {described.get('scenario', 'nominal')}",
             f"- duration: {f['last_t'] - f['first_t']:.3f} s, {f['steps']} control steps, "
             f"period {1e3 * dt:.3f} ms",
             "- versions: " + ", ".join(f"{k} {v}" for k, v in sorted(versions.items())),
             "", "## Tracking", "",
             "| joint | RMS error [rad] | max error [rad] | max abs torque [N m] | limit [N m] "
             "| time in saturation [s] |", "|---|---|---|---|---|---|"]
    for i, name in enumerate(model.joint_names):
        lines.append(f"| {name} | {f['rms_e'][i]:.3e} | {f['max_e'][i]:.3e} | "
                     f"{f['max_tau'][i]:.2f} | {data.limits[i]:.1f} | "
                     f"{f['saturated'][i] * dt:.3f} |")
    d = data.diagnostics
    fallbacks = {k: v for k, v in d.items() if "fallback" in k}
    stats = data.recording.stats
    lines += ["", f"Over all joints: RMS ||e|| = {f['rms_norm']:.3e} rad, "
              f"max ||e|| = {f['max_norm']:.3e} rad; time with any joint in saturation "
              f"{f['any_saturated'] * dt:.3f} s.", "",
              "## Messages and solver", "",
              f"- states missing from the file (gaps in the /joint_states stamps): "
              f"{data.missed_states}",
              f"- control steps without any recorded state: {data.recording.gaps()[0]}",
              f"- lost by the recorder: {len(stats.losses)} messages located"
              + "".join(f"; {loss.line()}" for loss in stats.losses[:3])
              + f"; {stats.reconstructed} states rebuilt from the tracking error; "
              f"{stats.trailing} trailing unpaired commands",
              f"- dropped / bad messages (controller diagnostics): "
              f"{d.get('dropped messages (total)', 'not reported')}"
              + (f" (last reason: {d['last drop reason']})" if d.get("last drop reason") else ""),
              "- solver fallbacks: " + (", ".join(fallbacks.values()) + " (torque QP "
                                         + ("on" if p.get("torque_qp.enabled") else "off") + ")"
                                         if fallbacks else "not reported (no torque QP)"),
              f"- controller loop time: mean {d.get('loop time mean [ms]', 'n/a')} ms, "
              f"max {d.get('loop time max [ms]', 'n/a')} ms (last diagnostics period)",
              "- file: " + ("TRUNCATED (writer killed); " if data.run.truncated else "")
              + ", ".join(f"{t} {c}" for t, c in sorted(data.counts.items())), ""]
    if result is not None:
        worst = float(np.max(result.deviation, initial=0.0))
        verdict = "OK" if worst <= offline_replay.DEFAULT_TOLERANCE else "MISMATCH"
        inexact = [s for s in result.segments if not s.exact]
        lines += ["## Replay check", "",
                  f"Offline replay of the recorded states: max |replayed - recorded| torque "
                  f"{worst:.3e} N m ({verdict} at {offline_replay.DEFAULT_TOLERANCE:g} N m)"
                  + (f"; {len(inexact)} segment(s) not replayable exactly: "
                     + "; ".join(f"t = {s.start_t:.3f} s: {s.why}" for s in inexact)
                     if inexact else "") + ".", ""]
    lines += ["## Plots", ""] + [f"![{os.path.basename(x)}]({os.path.basename(x)})"
                                 for x in plots] + [""]
    return "\n".join(lines)


def write_report(path: str, out_dir: str) -> str:
    """Write the PNGs and `summary.md` into out_dir; return the summary's path. The replay
    runs beside the figures' pass and the plots that do not need it (`_Beside`)."""
    os.makedirs(out_dir, exist_ok=True)
    beside = _Beside(path)
    try:
        data = _read(path)
        plots = [plot_tracking(data, out_dir), plot_error(data, out_dir),
                 plot_torques(data, out_dir), plot_estimates(data, out_dir),
                 plot_timing(data, out_dir)]
    except BaseException:
        beside.stop()
        raise
    result = beside.result()
    plots.insert(4, plot_law_signals(data, result, out_dir))
    plots = [x for x in plots if x]
    summary_path = os.path.join(out_dir, "summary.md")
    with open(summary_path, "w", encoding="utf-8") as f:
        f.write(summary(data, result, plots))
    return summary_path
