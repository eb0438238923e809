"""Report of a recorded run (ROS-free): PNG plots and a markdown summary.

Plots: desired vs actual per joint, tracking error, torques against their limits, parameter
estimates, the law's internal signals (boundary layer, Lyapunov function; from an offline
replay, which also checks the run), loop timing. The summary has RMS / max error per joint,
time in saturation, dropped / bad messages, solver fallbacks and the run's description.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from torque_control.errors import TorqueControlError  # noqa: E402

from . import offline_replay, run_info  # noqa: E402
from .contract import DIAGNOSTICS_TOPIC, ESTIMATES_TOPIC, STATE_TOPIC, stamp_ns  # noqa: E402
from .mcap_reader import McapRun  # noqa: E402

_SATURATION_TOL = 1e-6  # [N m]
_SIGNAL_LABELS = {"V": "V (Lyapunov)", "BtPzeta_norm": "||B^T P zeta||", "rho": "rho (bound)",
                  "in_boundary_layer": "boundary layer", "blend_weight": "blend weight",
                  "dy_norm": "||dy||", "dpi_norm": "||dpi||", "Ytr_norm": "||Y^T r||"}


@dataclass
class RunData:
    recording: offline_replay.Recording
    run: McapRun
    t: np.ndarray          # (K,) stamps of the answered states [s]
    q: np.ndarray
    q_d: np.ndarray
    tau: np.ndarray        # commanded
    limits: np.ndarray     # (n,) symmetric torque limits [N m]
    stamps_ns: np.ndarray        # every recorded state stamp, sorted
    state_log_ns: np.ndarray     # and its receipt (log) time
    compute_ms: np.ndarray       # (P, 3): log time [s], mean, max compute time per status
    diagnostics: dict      # last status: key -> value
    missed_states: int     # gaps in the state stamps (more than 1.5 nominal periods)


def read(path: str) -> RunData:
    recording = offline_replay.load(path, strict=False)
    run = McapRun(path)
    steps = [s for s in recording.steps if s.q is not None and s.tau is not None
             and s.reference is not None]  # lost parts: located by the replay, not plotted
    if not steps:
        raise TorqueControlError(f"{path}: no command recorded")
    state_log, compute, diagnostics = {}, [], {}
    for m in run.messages:
        if m.topic == STATE_TOPIC:
            state_log.setdefault(stamp_ns(m.decode().header.stamp), m.log_time_ns)
        elif m.topic == DIAGNOSTICS_TOPIC:
            for status in m.decode().status:
                values = {kv.key: kv.value for kv in status.values}
                diagnostics.update(values)
                if "loop time max [ms]" in values:
                    compute.append((m.log_time_ns * 1e-9, float(values["loop time mean [ms]"]),
                                    float(values["loop time max [ms]"])))
    stamps = np.array(sorted(state_log))
    periods = np.diff(stamps)
    nominal = np.median(periods) if periods.size else 0
    return RunData(recording, run, np.array([s.stamp_ns for s in steps]) * 1e-9,
                   np.array([s.q for s in steps]), np.array([s.reference[0] for s in steps]),
                   np.array([s.tau for s in steps]), offline_replay.torque_limits(
                       recording.parameters, recording.model),
                   stamps, np.array([state_log[s] for s in stamps]),
                   np.array(compute).reshape(-1, 3), diagnostics,
                   int(np.sum(np.round(periods / nominal) - 1)) if periods.size else 0)


# --- plots ------------------------------------------------------------------------------
def _short(name: str) -> str:
    return name.replace("lbr_iiwa_", "").replace("panda_", "")


def _per_joint_figure(data: RunData, title: str):
    n = data.recording.model.n
    fig, axes = plt.subplots(n, 1, figsize=(10, 1.6 * n + 1), sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes[:, 0]


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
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
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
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
    messages = data.run.topic(ESTIMATES_TOPIC)
    if not messages:
        return None
    pi_hat = np.array([m.decode().data for m in messages])
    t = data.t[:len(pi_hat)]
    pi_0 = data.recording.model.pi
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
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


def plot_law_signals(data: RunData, signals: dict, out_dir: str) -> str | None:
    """Scalar signals of the law's state() (boundary layer, V, ...) from the replay."""
    scalars = {k: v for k, v in signals.items() if v.ndim == 1}
    if not scalars:
        return None
    fig, axes = plt.subplots(len(scalars), 1, figsize=(10, 1.8 * len(scalars) + 1),
                             sharex=True, squeeze=False)
    fig.suptitle("Internal signals of the law (offline replay)")
    t = data.t[:len(next(iter(scalars.values())))]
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
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(10, 9))
    fig.suptitle("Loop timing")
    if data.stamps_ns.size:
        wall = (data.state_log_ns - data.state_log_ns[0]) * 1e-9
        sim = (data.stamps_ns - data.stamps_ns[0]) * 1e-9
        ax1.plot(wall, sim, color="tab:blue", label="sim time of the states")
        ax1.plot([0, max(wall[-1], 1e-9)], [0, max(wall[-1], 1e-9)], "--", color="grey",
                 label="real time")
        ax1.legend(loc="upper left", fontsize="small")
        periods = np.diff(data.state_log_ns) * 1e-6
        if periods.size:
            ax3.hist(periods, bins=80, color="tab:purple", log=True)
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
def _saturated(data: RunData) -> np.ndarray:
    return np.abs(data.tau) >= data.limits - _SATURATION_TOL


def summary(data: RunData, result, plots: list[str]) -> str:
    model = data.recording.model
    p = data.recording.parameters
    e = data.q_d - data.q
    dt = float(np.median(np.diff(data.t))) if len(data.t) > 1 else 0.0
    sat = _saturated(data)
    described = data.run.metadata.get(run_info.RUN, {})
    versions = data.run.metadata.get(run_info.VERSIONS, {})
    lines = [f"# Run report: {os.path.basename(data.recording.path)}", "",
             f"- recorded by: {described.get('recorded_by', 'unknown')}",
             f"- controller: {p.get('controller_type')} on {p.get('robot')} "
             f"({model.n} joints), scenario {p.get('scenario', 'nominal')}",
             f"- duration: {data.t[-1] - data.t[0]:.3f} s, {len(data.t)} control steps, "
             f"period {1e3 * dt:.3f} ms",
             "- versions: " + ", ".join(f"{k} {v}" for k, v in sorted(versions.items())),
             "", "## Tracking", "",
             "| joint | RMS error [rad] | max error [rad] | max abs torque [N m] | limit [N m] "
             "| time in saturation [s] |", "|---|---|---|---|---|---|"]
    for i, name in enumerate(model.joint_names):
        lines.append(f"| {name} | {np.sqrt(np.mean(e[:, i] ** 2)):.3e} | "
                     f"{np.max(np.abs(e[:, i])):.3e} | {np.max(np.abs(data.tau[:, i])):.2f} | "
                     f"{data.limits[i]:.1f} | {np.count_nonzero(sat[:, i]) * dt:.3f} |")
    norm = np.linalg.norm(e, axis=1)
    d = data.diagnostics
    fallbacks = {k: v for k, v in d.items() if "fallback" in k}
    counts = data.run.counts()
    lines += ["", f"Over all joints: RMS ||e|| = {np.sqrt(np.mean(norm ** 2)):.3e} rad, "
              f"max ||e|| = {np.max(norm):.3e} rad; time with any joint in saturation "
              f"{np.count_nonzero(np.any(sat, axis=1)) * dt:.3f} s.", "",
              "## Messages and solver", "",
              f"- states missing from the file (gaps in the /joint_states stamps): "
              f"{data.missed_states}",
              f"- control steps missing between recorded ones: {data.recording.gaps()[0]}",
              f"- lost by the recorder: {data.recording.unpaired} commands vs references"
              f" unpaired, {data.recording.reconstructed} states rebuilt from the tracking "
              "error",
              f"- dropped / bad messages (controller diagnostics): "
              f"{d.get('dropped messages (total)', 'not reported')}"
              + (f" (last reason: {d['last drop reason']})" if d.get("last drop reason") else ""),
              "- solver fallbacks: " + (", ".join(fallbacks.values()) + " (torque QP "
                                         + ("on" if p.get("torque_qp.enabled") else "off") + ")"
                                         if fallbacks else "not reported (no torque QP)"),
              f"- controller loop time: mean {d.get('loop time mean [ms]', 'n/a')} ms, "
              f"max {d.get('loop time max [ms]', 'n/a')} ms (last diagnostics period)",
              "- file: " + ("TRUNCATED (writer killed); " if data.run.truncated else "")
              + ", ".join(f"{t} {c}" for t, c in sorted(counts.items())), ""]
    if result is not None:
        worst = float(np.max(result.deviation, initial=0.0))
        verdict = "OK" if worst <= offline_replay.DEFAULT_TOLERANCE else "MISMATCH"
        lines += ["## Replay check", "",
                  f"Offline replay of the recorded states: max |replayed - recorded| torque "
                  f"{worst:.3e} N m ({verdict} at {offline_replay.DEFAULT_TOLERANCE:g} N m).", ""]
    lines += ["## Plots", ""] + [f"![{os.path.basename(x)}]({os.path.basename(x)})"
                                 for x in plots] + [""]
    return "\n".join(lines)


def write_report(path: str, out_dir: str) -> str:
    """Write the PNGs and `summary.md` into out_dir; return the summary's path."""
    os.makedirs(out_dir, exist_ok=True)
    data = read(path)
    try:
        result = offline_replay.replay(data.recording)
    except TorqueControlError:
        result = None
    plots = [plot_tracking(data, out_dir), plot_error(data, out_dir),
             plot_torques(data, out_dir), plot_estimates(data, out_dir),
             plot_law_signals(data, result.signals if result else {}, out_dir),
             plot_timing(data, out_dir)]
    plots = [x for x in plots if x]
    summary_path = os.path.join(out_dir, "summary.md")
    with open(summary_path, "w", encoding="utf-8") as f:
        f.write(summary(data, result, plots))
    return summary_path
