"""The report's PNG plots (matplotlib, imported at the first plot): tracking, error,
torques against their limits, parameter estimates, the law's internal signals (from the
offline replay), loop timing. Each `plot_*(data, out_dir)` writes one file and returns its
path (None: nothing to plot).
"""

from __future__ import annotations

import os

import numpy as np

from .report_data import PERIOD_BINS_MS, RunData

_SIGNAL_LABELS = {"V": "V (Lyapunov)", "BtPzeta_norm": "||B^T P zeta||", "rho": "rho (bound)",
                  "in_boundary_layer": "boundary layer", "blend_weight": "blend weight",
                  "dy_norm": "||dy||", "dpi_norm": "||dpi||", "Ytr_norm": "||Y^T r||"}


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

