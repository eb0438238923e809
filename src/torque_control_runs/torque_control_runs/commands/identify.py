"""`torque-control identify RUN.mcap [RUN2.mcap ...] --out MODEL.yaml`: payload, link
inertias and joint friction from recorded runs (docs/identify.md)."""

from __future__ import annotations

import os
import sys

import numpy as np

from torque_control import identification
from torque_control.friction import SMOOTHING_VELOCITY
from torque_control.model import RobotModel

from torque_control_runs import identify_io
from torque_control_runs.cli_args import choice, integer, number, output_file


def modes(text: str) -> tuple:
    """`--identify payload,friction`: names of `identification.MODES`, separated by commas."""
    import argparse

    chosen = tuple(x.strip() for x in text.split(","))
    unknown = [x for x in chosen if x not in identification.MODES]
    if unknown or not all(chosen):
        raise argparse.ArgumentTypeError(
            f"unknown {', '.join(map(repr, unknown)) or 'empty name'}; choose from "
            f"{', '.join(identification.MODES)}, separated by commas")
    return chosen


def add_arguments(parser) -> None:
    parser.add_argument("runs", nargs="+", metavar="RUN.mcap",
                        help="recorded runs (sim --record or bringup), fitted together")
    parser.add_argument("--out", required=True, metavar="MODEL.yaml",
                        help="the params file written (the edited URDF beside it, .urdf)")
    parser.add_argument("--identify", type=modes, default=("payload", "friction"),
                        metavar="WHAT", help="payload (one body fixed to the last link), links "
                        "(every body) and/or friction, separated by commas (default: "
                        "payload,friction; payload and links exclude each other)")
    parser.add_argument("--holdout", action="append", default=[], metavar="RUN.mcap",
                        help="a run not fitted, on which the prediction is also measured "
                             "(repeatable)")
    parser.add_argument("--torque", default="command", metavar="SOURCE",
                        type=choice("torque source", identify_io.TORQUE_SOURCES),
                        help="command: the recorded commands, clipped to the torque limits; "
                             "effort: the JointState effort field, the torque applied over "
                             "the step before each state (default: %(default)s)")
    parser.add_argument("--robot", metavar="ROBOT",
                        help="the nominal model (iiwa, panda or a URDF; default: the "
                             "recording's /robot_description); its joints must be the "
                             "recording's")
    parser.add_argument("--cutoff", type=number(0.0, 1e4, lower_inclusive=False, unit="Hz"),
                        default=identification.DEFAULT_CUTOFF, metavar="HZ",
                        help="zero-phase low-pass cutoff (default: %(default)s Hz)")
    parser.add_argument("--every", type=integer(1, 1000), default=identification.DEFAULT_EVERY,
                        metavar="K", help="keep every K-th filtered sample (default: "
                                          "%(default)s)")
    parser.add_argument("--friction-smoothing", type=number(0.0, 100.0, lower_inclusive=False,
                                                            unit="rad/s"),
                        default=SMOOTHING_VELOCITY, metavar="VS",
                        help="v_s of the Coulomb term tanh(v / v_s) (default: %(default)s rad/s)")
    parser.add_argument("--pairing", choices=("auto",) + identification.PAIRINGS,
                        default="auto",
                        help="the state a step's mean acceleration is paired with: start (a "
                             "simulator stepping by semi-implicit Euler, as PyBullet does), "
                             "midpoint (a continuous arm); auto: start for this project's "
                             "simulator (sim --record, a recorded /plant node), else midpoint")
    parser.add_argument("--regularisation", type=number(0.0, 1.0), metavar="LAMBDA",
                        default=identification.DEFAULT_REGULARISATION,
                        help="weight of the pull toward the URDF, relative to the data "
                             "(default: %(default)s)")


def run(args) -> int:
    output_file(args.out, "--out")
    urdf_path = os.path.splitext(args.out)[0] + ".urdf"
    runs = [identify_io.read_run(p, args.cutoff, args.every, args.torque, args.pairing)
            for p in args.runs]
    holdout = [identify_io.read_run(p, args.cutoff, args.every, args.torque, args.pairing)
               for p in args.holdout]
    model = runs[0].model if args.robot is None else RobotModel.from_urdf(args.robot)
    for r in runs + holdout:
        identify_io.check_robot(r, model)
        if r.truncated:
            print(f"identify: note: {r.path} is truncated: used its {r.steps} readable steps",
                  file=sys.stderr)
    fit = identification.identify(model, identify_io.all_samples(runs), args.identify,
                                  args.friction_smoothing, args.regularisation)
    rms = {"nominal": identify_io.rms_per_joint(runs, model, identification.nominal_prediction),
           "identified": identify_io.rms_per_joint(runs, model, fit.predict)}
    if holdout:
        rms["holdout_nominal"] = identify_io.rms_per_joint(
            holdout, model, identification.nominal_prediction)
        rms["holdout_identified"] = identify_io.rms_per_joint(holdout, model, fit.predict)
    urdf = None
    if fit.payload is not None:
        urdf = identify_io.payload_urdf(model, fit)
    elif "links" in fit.modes:
        urdf = identify_io.links_urdf(model, fit)
    if urdf is not None:
        with open(urdf_path, "w", encoding="utf-8") as f:
            f.write(urdf)
    document = identify_io.params_document(
        model, fit, recordings=args.runs, holdout=args.holdout,
        urdf_path=urdf_path if urdf is not None else None,
        filter_text=runs[0].segments[0].description, rms=rms)
    identify_io.write_yaml(args.out, document)
    print(format_fit(model, fit, rms))
    print(f"identify: wrote {args.out}" + (f" and {urdf_path}" if urdf is not None else ""))
    return 0


def format_fit(model, fit, rms: dict) -> str:
    """The identified values and the torque-prediction RMS per joint."""
    lines = [f"identified {', '.join(fit.modes)} on {model.n} joints: {fit.base_rank} base "
             f"parameters, condition number {fit.condition:.3g}"]
    payload = fit.payload_summary()
    if payload is not None:
        com = ", ".join(f"{x:.4g}" for x in payload["com"])
        lines.append(f"payload: {payload['mass']:.4g} kg at ({com}) m in "
                     f"{model.joint_names[-1]}'s frame")
    header = f"{'joint':<28}" + "".join(f"{i + 1:>10}" for i in range(model.n))
    lines += ["", header]
    if "friction" in fit.modes:
        lines.append(f"{'viscous b [N m s/rad]':<28}" + "".join(f"{x:>10.4g}" for x in
                                                                fit.viscous))
        lines.append(f"{'coulomb f_c [N m]':<28}" + "".join(f"{x:>10.4g}" for x in fit.coulomb))
    for key, label in (("nominal", "rms nominal [N m]"), ("identified", "rms identified [N m]"),
                       ("holdout_nominal", "held-out nominal [N m]"),
                       ("holdout_identified", "held-out identified [N m]")):
        if key in rms:
            lines.append(f"{label:<28}" + "".join(f"{x:>10.3g}" for x in rms[key]))
    if "holdout_identified" in rms:
        ratio = np.linalg.norm(rms["holdout_identified"]) / np.linalg.norm(rms["holdout_nominal"])
        lines.append(f"\nheld-out torque RMS, identified / nominal: {ratio:.3g}")
    return "\n".join(lines)


