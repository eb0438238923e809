"""`torque-control tune SPEC.yaml --trials N`: Ray Tune with OptunaSearch (TPE) over the
spec's `tune: gains` (`tune_search`). Writes into OUT: tune_trials.csv (a row per trial:
gains, objective, torque RMS, or the failed case's reason), best_gains.yaml (the controller
node's params file, `controller: ros__parameters:`, loaded unchanged by `bringup --config`,
the node and `sim --params-file`) and tune_pareto.png (objective vs torque RMS, the Pareto
front marked). Exit 1 when no trial succeeded."""

from __future__ import annotations

import csv
import logging
import os
import sys

import yaml
from torque_control.errors import TorqueControlError

from torque_control_runs import sweep_spec, tune_search
from torque_control_runs.cli_args import input_file, integer, output_dir
from torque_control_runs.commands.sweep import add_engine_arguments, start_engine

TRIALS_NAME, BEST_NAME, PLOT_NAME = "tune_trials.csv", "best_gains.yaml", "tune_pareto.png"
EXIT_NO_TRIAL = 1


def add_arguments(parser) -> None:
    parser.add_argument("spec", metavar="SPEC.yaml", help="the spec, with a tune: section "
                                                          "(docs/sweeps.md)")
    parser.add_argument("--trials", type=integer(1, 100_000), default=20, metavar="N",
                        help="trials of the searcher (default: %(default)s)")
    parser.add_argument("--out", default=".", metavar="DIR",
                        help=f"directory of {TRIALS_NAME}, {BEST_NAME}, {PLOT_NAME} "
                             "(default: the current one)")
    add_engine_arguments(parser)


def _trial(config: dict, spec=None) -> dict:
    return tune_search.evaluate(spec, config)


def run(args) -> int:
    input_file(args.spec, "spec")
    spec = tune_search.parse(sweep_spec.load(args.spec))
    if args.serial:
        raise TorqueControlError("--serial: tune runs on Ray Tune (use --workers 1)")
    output_dir(args.out, "--out")
    start_engine(args)
    from ray import tune
    from ray.tune.search.optuna import OptunaSearch

    space = {name: (tune.loguniform if log else tune.uniform)(low, high)
             for name, (low, high, log) in spec.ranges.items()}
    searcher = OptunaSearch(metric="objective", mode="min", seed=spec.seed)
    tuner = tune.Tuner(
        tune.with_parameters(_trial, spec=spec), param_space=space,
        tune_config=tune.TuneConfig(search_alg=searcher, num_samples=args.trials),
        run_config=tune.RunConfig(storage_path=os.path.abspath(os.path.join(args.out,
                                                                              "tune_state")),
                                  name="tune", verbose=0,
                                  failure_config=tune.FailureConfig(max_failures=0)))
    logging.getLogger("ray.tune").setLevel(logging.CRITICAL)  # a failed trial is a row
    trials = [_trial_row(r, spec) for r in tuner.fit()]
    write_outputs(args.out, spec, trials)
    ok = [t for t in trials if t["status"] == "ok"]
    print(f"tune: {len(trials)} trials, {len(trials) - len(ok)} failed; tables in {args.out}")
    if not ok:
        print("tune: error: no trial succeeded; see the reasons in "
              f"{os.path.join(args.out, TRIALS_NAME)}", file=sys.stderr)
        return EXIT_NO_TRIAL
    best = min(ok, key=lambda t: t["objective"])
    print(f"tune: best {spec.objective} {spec.metric} {best['objective']:.6g} with "
          + ", ".join(f"{k}={best[k]:.6g}" for k in spec.ranges)
          + f" -> {os.path.join(args.out, BEST_NAME)}")
    return 0


def _trial_row(result, spec) -> dict:
    row = {"trial_id": (result.metrics or {}).get("trial_id", ""), **result.config}
    if result.error is not None:
        cause = getattr(result.error, "cause", None) or result.error
        lines = [x.strip() for x in str(cause).splitlines() if x.strip()]
        return {**row, "status": "failed", "error": lines[0] if lines else repr(cause)}
    metrics = {k: v for k, v in result.metrics.items()
               if k == "objective" or k == "torque_rms" or k.startswith(spec.metric + "_")}
    return {**row, "status": "ok", "error": "", **metrics}


def write_outputs(out: str, spec, trials: list[dict]) -> None:
    columns = ["trial_id", *spec.ranges, "status", "error", "objective", "torque_rms",
               *(f"{spec.metric}_{i}" for i in range(len(spec.cases)))]
    with open(os.path.join(out, TRIALS_NAME), "w", encoding="utf-8", newline="") as f:
        writer = csv.DictWriter(f, columns, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        writer.writerows(trials)
    ok = [t for t in trials if t["status"] == "ok"]
    if ok:
        best = min(ok, key=lambda t: t["objective"])
        with open(os.path.join(out, BEST_NAME), "w", encoding="utf-8") as f:
            f.write(best_params_yaml(spec, best))
        plot(os.path.join(out, PLOT_NAME), spec, ok, best)


def best_params_yaml(spec, best: dict) -> str:
    """The controller node's params file with the best gains (and the law, robot, QP)."""
    params = {}
    arms = {c.arm for c in spec.cases}
    if len(arms) == 1:
        params["robot"] = arms.pop()
    params["controller_type"] = spec.law
    qps = {c.torque_qp for c in spec.cases}
    if len(qps) == 1:
        qp = qps.pop()
        params["torque_qp.enabled"] = qp != sweep_spec.NO_QP
        if qp != sweep_spec.NO_QP:
            params["torque_qp.weighting"] = qp
    params.update({name: float(best[name]) for name in spec.ranges})
    head = (f"# torque-control tune: best of the trials, {spec.objective} {spec.metric} "
            f"{best['objective']:.6g} across {len(spec.cases)} cases\n")
    return head + yaml.safe_dump({"controller": {"ros__parameters": params}}, sort_keys=False)


def plot(path: str, spec, ok: list[dict], best: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    error = [t["objective"] for t in ok]
    torque = [t["torque_rms"] for t in ok]
    front = tune_search.pareto_front(error, torque)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.scatter(torque, error, s=14, color="0.6", label="trial")
    ax.plot([torque[i] for i in front], [error[i] for i in front], "o-", color="tab:red",
            markersize=5, label="Pareto front")
    ax.plot([best["torque_rms"]], [best["objective"]], "*", color="tab:blue", markersize=14,
            label="best (promoted)")
    ax.set_xlabel(f"torque RMS [N m] ({spec.objective} over the cases)")
    ax.set_ylabel(f"{spec.metric} ({spec.objective})")
    ax.set_yscale("log")
    ax.set_title(f"tune {spec.law}: {len(ok)} successful trials")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
