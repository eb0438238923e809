"""`torque-control scenarios`: every law of the registry on every scenario (and saturation
once more with the mass-inverse torque QP, with the law's default QP, time scaling alone and
time scaling with the default QP); writes DIR/scenarios.md and DIR/scenarios.png and prints
the markdown table. A progress line per run goes to stderr."""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from torque_control.errors import TorqueControlError
from torque_control.laws import law_names
from torque_control_sim.experiment import prepare_run
from torque_control_sim.scenarios import SCENARIOS, build_scenario

from torque_control_runs.cli_args import (MAX_SEED, MAX_SIM_DURATION, MIN_SIM_DURATION, integer,
                                          number, output_dir)

QP_CASE = ("saturation", "mass_inverse")  # the QP's point: under saturation
# `saturation` puts gravity alone at 0.92 of a limit on the iiwa: sim's default margin (0.8)
# admits no timing there
SATURATION_MARGIN = 0.95


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="reports", metavar="DIR",
                        help="directory of scenarios.md and scenarios.png (default: %(default)s)")
    parser.add_argument("--duration", type=number(MIN_SIM_DURATION, MAX_SIM_DURATION, unit="s"),
                        default=5.0, metavar="S",
                        help="simulated time per run [s] (default: %(default)s)")
    parser.add_argument("--robot", default="iiwa", metavar="ROBOT",
                        help="iiwa, panda or a URDF path (default: %(default)s)")
    parser.add_argument("--seed", type=integer(0, MAX_SEED), default=0,
                        help="seed of the scenarios' random parts (default: %(default)s)")
    parser.add_argument("--time-scaling-margin", metavar="M", default=SATURATION_MARGIN,
                        type=number(0.0, 1.0, lower_inclusive=False),
                        help="the time-scaling columns: the fraction of the torque limits the "
                             "retimed motion may need, in (0, 1] (default: %(default)s)")


def cases() -> list[tuple[str, str, str | None, bool]]:
    """(column label, scenario, torque QP weighting or None, time scaling)."""
    out = [(name, name, None, False) for name in SCENARIOS]
    saturation = QP_CASE[0]
    return out + [(f"{saturation} + QP", *QP_CASE, False),
                  (f"{saturation} + default QP", saturation, "default", False),
                  (f"{saturation} + TS", saturation, None, True),
                  (f"{saturation} + TS + default QP", saturation, "default", True)]


def run(args) -> int:
    output_dir(args.out, "--out")
    laws, columns = law_names(), cases()
    scenarios = {name: build_scenario(name, args.robot, args.seed)
                 for name in dict.fromkeys(s for _, s, _, _ in columns)}
    results, notes, stretches = {}, {}, {}
    total, done = len(laws) * len(columns), 0
    for label, scenario_name, qp, scaled in columns:
        scaling = dict(time_scaling="limits", torque_margin=args.time_scaling_margin) \
            if scaled else {}
        for law in laws:
            done += 1
            started = time.perf_counter()
            try:
                sim_run = prepare_run(law, scenarios[scenario_name], args.duration, qp,
                                      **scaling)
                if sim_run.retimed is not None:
                    stretches[label] = sim_run.retimed.stretch
                try:
                    results[law, label] = sim_run.simulate().metrics
                finally:
                    sim_run.close()
                status = f"rms {results[law, label].rms_error:.3g} rad"
            except (TorqueControlError, np.linalg.LinAlgError) as exc:
                # no robust design (alpha >= 1), a law that diverged (non-finite torque)
                notes[law, label] = str(exc)
                status = f"n/a: {exc}"
            print(f"[{done}/{total}] {law} on {label}: {status} "
                  f"({time.perf_counter() - started:.1f} s)", file=sys.stderr, flush=True)
    os.makedirs(args.out, exist_ok=True)
    table = markdown(laws, [c[0] for c in columns], results, notes, args, stretches)
    with open(os.path.join(args.out, "scenarios.md"), "w", encoding="utf-8") as f:
        f.write(table)
    plot(os.path.join(args.out, "scenarios.png"), laws, [c[0] for c in columns], results, args)
    print(table, end="")
    return 0


def markdown(laws, labels, results, notes, args, stretches=None) -> str:
    def section(title, key, fmt):
        rows = [f"### {title}", "", "| law | " + " | ".join(labels) + " |",
                "|---|" + "---:|" * len(labels)]
        for law in laws:
            cells = [fmt(getattr(results[law, c], key)) if (law, c) in results else "n/a"
                     for c in labels]
            rows.append(f"| {law} | " + " | ".join(cells) + " |")
        return rows + [""]

    lines = [f"## Every law on every scenario ({args.robot}, standard sinusoid, "
             f"{args.duration:g} s, 1 kHz, seed {args.seed})", ""]
    lines += section("RMS tracking error [rad]", "rms_error", lambda x: f"{x:.3g}")
    lines += section("RMS error over the last 20 % [rad]", "final_rms_error",
                     lambda x: f"{x:.3g}")
    lines += section("Max commanded torque [N m]", "max_abs_torque", lambda x: f"{x:.3g}")
    lines += section("Commanded torques outside the limits [samples]", "limit_violations",
                     lambda x: f"{x:d}")
    lines += ["Scenarios: " + "; ".join(f"`{n}`: {s.description}" for n, s in
                                        SCENARIOS.items())
              + f"; `{QP_CASE[0]} + QP`: {QP_CASE[0]} with the {QP_CASE[1]} torque QP; "
              "`default QP`: the law's own metric (`--torque-qp default`); `TS`: the motion "
              f"retimed within {args.time_scaling_margin:g} x the torque limits "
              "(`--time-scaling limits`, docs/math.md section 10)"
              + "".join(f"; {label}: stretch {x:.3g}" for label, x in (stretches or {}).items())
              + ".", ""]
    for (law, label), why in notes.items():
        lines.append(f"- n/a {law} on {label}: {why}")
    return "\n".join(lines).rstrip("\n") + "\n"


def plot(path, laws, labels, results, args) -> None:
    """Grouped bars: RMS error per scenario (groups) and law (colours), log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(13, 6), layout="constrained")
    bottom = ax.get_xaxis_transform()  # x in data, y in axes fraction
    width = 0.8 / len(laws)
    colours = plt.get_cmap("tab10").colors
    for i, law in enumerate(laws):
        xs, ys = [], []
        for j, label in enumerate(labels):
            x = j - 0.4 + (i + 0.5) * width
            value = results[law, label].rms_error if (law, label) in results else math.nan
            if math.isfinite(value):
                xs.append(x)
                ys.append(value)
            else:
                ax.text(x, 0.02, "n/a", rotation=90, ha="center", va="bottom", fontsize=8,
                        transform=bottom)
        ax.bar(xs, ys, width, label=law, color=colours[i % len(colours)])
    ax.set_yscale("log")
    ax.set_xticks(range(len(labels)), labels)
    ax.set_ylabel("RMS tracking error [rad]")
    ax.set_title(f"Tracking error per law and scenario ({args.robot}, {args.duration:g} s)")
    ax.grid(axis="y", which="major", alpha=0.4)
    fig.legend(ncols=len(laws), fontsize=9, loc="outside lower center")
    fig.savefig(path, dpi=110)
    plt.close(fig)
