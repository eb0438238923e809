"""Report of a recorded run (ROS-free): PNG plots and a markdown summary.

Plots (`report_plots`): desired vs actual per joint, tracking error, torques against their
limits, parameter estimates, the law's internal signals (boundary layer, Lyapunov function;
from an offline replay, which also checks the run), loop timing. The summary has RMS / max
error per joint, time in saturation, dropped / bad messages, solver fallbacks and the run's
description. The figures are read in one pass (`report_data`); the replay runs beside it.
"""

from __future__ import annotations

import os
from multiprocessing import get_context

import numpy as np

from torque_control.errors import TorqueControlError

from . import offline_replay, run_info, steps_beside
from .report_data import RunData, read_run
from .report_plots import (plot_error, plot_estimates, plot_law_signals, plot_timing,
                           plot_torques, plot_tracking)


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
        return offline_replay.replay(offline_replay.load(path))
    except TorqueControlError:
        return None


def read(path: str, replay: bool = False):
    """The run's figures and plot series in one pass over the file; with `replay`, the
    offline replay of the file beside it (`_Beside`): (RunData, ReplayResult or None)."""
    beside = _Beside(path) if replay else None
    try:
        data = read_run(path)
    except BaseException:
        if beside is not None:
            beside.stop()
        raise
    return data, (beside.result() if beside is not None else None)


# --- summary ----------------------------------------------------------------------------
def scenario(run) -> str:
    """The run's scenario: the run description's (`sim --record`), else the recorded plant
    parameters' (a bringup recording), else unknown."""
    described = run.metadata.get(run_info.RUN, {}).get("scenario")
    plant = run.metadata.get(run_info.PARAMETERS + "plant")
    recorded = run_info.read_parameters(plant)[0].get("scenario") if plant else None
    return described or recorded or "unknown"


def summary(data: RunData, result, plots: list[str]) -> str:
    model = data.recording.model
    p = data.recording.parameters
    f = data.figures
    dt = (f["last_t"] - f["first_t"]) / max(f["steps"] - 1, 1)
    described = data.run.metadata.get(run_info.RUN, {})
    versions = data.run.metadata.get(run_info.VERSIONS, {})
    lines = [f"# Run report: {os.path.basename(data.recording.path)}", "",
             f"- recorded by: {described.get('recorded_by', 'unknown')}",
             f"- controller: {p.get('controller_type', 'unknown')} on {p.get('robot', 'unknown')} "
             f"({model.n} joints), scenario {scenario(data.run)}",
             f"- duration: {f['last_t'] - f['first_t']:.3f} s, {f['steps']} control steps, "
             f"period {1e3 * dt:.3f} ms",
             "- versions: " + (", ".join(f"{k} {v}" for k, v in sorted(versions.items()))
                               or "unknown"),
             "", "## Tracking", "",
             "| joint | RMS error [rad] | max error [rad] | max abs torque [N m] | limit [N m] "
             "| time in saturation [s] |", "|---|---|---|---|---|---|"]
    for i, name in enumerate(model.joint_names):
        lines.append(f"| {name} | {f['rms_e'][i]:.3e} | {f['max_e'][i]:.3e} | "
                     f"{f['max_tau'][i]:.2f} | {data.limits[i]:.1f} | "
                     f"{f['saturated'][i] * dt:.3f} |")
    d = data.diagnostics
    fallbacks = {k: v for k, v in d.items() if "fallback" in k}
    qp = {True: "on", False: "off"}.get(p.get("torque_qp.enabled"), "unknown")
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
              "- solver fallbacks: " + (", ".join(fallbacks.values()) if fallbacks else
                                        "not reported") + f" (torque QP {qp})",
              f"- controller loop time: mean {d.get('loop time mean [ms]', 'unknown')} ms, "
              f"max {d.get('loop time max [ms]', 'unknown')} ms (last diagnostics period)",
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
        data = read_run(path)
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
