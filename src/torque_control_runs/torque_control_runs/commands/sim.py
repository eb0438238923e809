"""`torque-control sim`: one law on one scenario without ROS (PyBullet plant, 1 kHz lockstep);
prints the tracking metrics as a table or as JSON."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from torque_control import settings
from torque_control.errors import TorqueControlError
from torque_control.laws import law_class
from torque_control.model import RobotModel
from torque_control.time_scaling import DEFAULT_TORQUE_MARGIN, TIME_SCALINGS
from torque_control.trajectories import motion_scale
from torque_control_sim.effects import MAX_VELOCITY_NOISE, MeasurementNoise
from torque_control_sim.experiment import prepare_run
from torque_control_sim.scenarios import build_scenario, scenario_names, scenario_parts

from torque_control_runs import sim_settings
from torque_control_runs.cli_args import (MAX_SEED, MAX_SIM_DURATION, MIN_SIM_DURATION, choice,
                                          integer, number, output_file)


# the choices of the controller's settings (`torque_control.settings`), by the same names
LAWS = settings.BY_NAME["controller_type"].choices
WEIGHTINGS = settings.BY_NAME["torque_qp.weighting"].choices
SOLVERS = settings.BY_NAME["torque_qp.solver"].choices


def add_arguments(parser) -> None:
    parser.add_argument("--controller", required=True, metavar="NAME",
                        type=choice("controller", LAWS),
                        help=f"control law: {', '.join(LAWS)}")
    parser.add_argument("--scenario", default="nominal", metavar="NAME",
                        type=_scenario,
                        help=f"plant truth vs model: {', '.join(scenario_names())}, or several "
                             "combined with + (e.g. payload+friction; default: %(default)s)")
    parser.add_argument("--payload-mass", metavar="KG",
                        type=number(0.0, 1000.0, lower_inclusive=False, unit="kg"),
                        help="--scenario payload: this mass instead of the one sized to the "
                             "arm (3 kg, or half of what it holds statically)")
    parser.add_argument("--robot", default="iiwa", metavar="ROBOT",
                        help="iiwa, panda or a URDF path (default: %(default)s)")
    parser.add_argument("--joints", metavar="J1,J2,...", type=joint_names,
                        help="the controlled joints, e.g. an arm's without its gripper "
                             "(default: every revolute and prismatic joint, or the robot's "
                             "own list); the others are held at 0 within their limits, in "
                             "the model and the plant alike")
    parser.add_argument("--xacro-arg", metavar="NAME:=VALUE", type=xacro_arg,
                        action="append", default=[],
                        help="a <xacro:arg> of a --robot .xacro file (repeatable)")
    parser.add_argument("--duration", type=number(MIN_SIM_DURATION, MAX_SIM_DURATION, unit="s"),
                        default=10.0, metavar="S",
                        help="simulated time [s] (default: %(default)s)")
    parser.add_argument("--torque-qp", metavar="WEIGHTING", type=choice("weighting", WEIGHTINGS),
                        help="optimise the torque within the limits after the law: "
                             f"{', '.join(WEIGHTINGS)} (default: none, the actuators clip)")
    parser.add_argument("--qp-solver", metavar="SOLVER", type=choice("QP solver", SOLVERS),
                        help="torque QP solver: primal (OSQP) or dual (default: "
                             f"{settings.BY_NAME['torque_qp.solver'].default})")
    parser.add_argument("--time-scaling", default="none", metavar="NAME",
                        type=choice("time scaling", TIME_SCALINGS),
                        help="limits: retime the motion along its path (TOPP-RA) so that the "
                             "model's torque stays within the margin x the torque limits "
                             "(default: %(default)s)")
    parser.add_argument("--time-scaling-margin", metavar="M",
                        type=number(0.0, 1.0, lower_inclusive=False),
                        help="--time-scaling limits: the fraction of the torque limits the "
                             f"retimed motion may need, in (0, 1] (default: "
                             f"{DEFAULT_TORQUE_MARGIN:g})")
    parser.add_argument("--measurement-noise", nargs=2, metavar=("Q_STD", "V_STD"),
                        type=number(0.0, MAX_VELOCITY_NOISE),
                        help="Gaussian noise on the measured q [rad] and v [rad/s] (standard "
                             "deviations; seeded by --seed): the plant's state, not its physics")
    parser.add_argument("--seed", type=integer(0, MAX_SEED), default=0,
                        help="seed of the scenario's random parts (default: %(default)s)")
    parser.add_argument("--excitation", metavar="traj.yaml",
                        help="track this excitation (`torque-control excitation`) instead of "
                             "the standard motion, e.g. to record a run for `identify`")
    sim_settings.add_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON")
    parser.add_argument("--record", metavar="RUN.mcap",
                        help="also write the run as the ROS nodes' recording (MCAP), for "
                             "`torque-control replay` and `report`")


def _noise(args, n: int):
    if not args.measurement_noise:
        return None
    return MeasurementNoise(n, *args.measurement_noise, seed=args.seed)


def _scenario(text: str) -> str:
    """argparse type: a scenario or a combination (`scenarios.scenario_parts`)."""
    for part in text.split("+"):  # an unknown one with the closest name
        choice("scenario", scenario_names())(part)
    try:
        scenario_parts(text)
    except TorqueControlError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def run(args) -> int:
    law_class(args.controller)  # an unknown name fails before the models are built
    if args.time_scaling_margin is not None and args.time_scaling != "limits":
        raise TorqueControlError("--time-scaling-margin needs --time-scaling limits")
    margin = DEFAULT_TORQUE_MARGIN if args.time_scaling_margin is None \
        else args.time_scaling_margin
    if args.record:  # before the run, not after it
        output_file(args.record, "--record")
    robot = args.robot if args.joints is None and not args.xacro_arg else \
        RobotModel.from_urdf(args.robot, args.joints, xacro_args=dict(args.xacro_arg))
    scenario = build_scenario(args.scenario, robot, args.seed, args.payload_mass)
    chosen = sim_settings.resolve(args, scenario.nominal, scenario.torque_limits)
    if chosen.ignored:
        print(f"sim: note: {args.params_file}: not used by sim: {', '.join(chosen.ignored)}",
              file=sys.stderr)
    motion = None
    if args.excitation:
        from torque_control_runs.commands.excitation import load

        motion = load(args.excitation, scenario.nominal)
    sim_run = prepare_run(chosen.controller, scenario, args.duration, chosen.torque_qp,
                          chosen.qp_solver, time_scaling=args.time_scaling,
                          torque_margin=margin, motion=motion, friction=chosen.friction,
                          noise=_noise(args, scenario.nominal.n), **chosen.gains)
    try:
        result = sim_run.simulate()
    finally:
        sim_run.close()
    if args.record:
        from torque_control_runs.sim_record import record_simulation

        record_simulation(args.record, result, sim_run.law, sim_run.trajectory,
                          robot=args.robot, scenario=args.scenario, seed=args.seed,
                          torque_limits=scenario.torque_limits, torque_qp=sim_run.torque_qp)
    summary = dict(controller=chosen.controller, scenario=args.scenario, robot=args.robot,
                   torque_qp=chosen.torque_qp, seed=args.seed,
                   # the motion and payload sized to the arm (`standard_sinusoid`, `payload_mass`)
                   motion_scale=motion_scale(scenario.nominal),
                   payload_mass=float(max(scenario.uncertainty.payload_mass)),
                   time_scaling=args.time_scaling, **_stretch(sim_run.retimed),
                   **result.metrics.as_dict())
    if sim_run.torque_qp is not None:
        summary["qp_fallbacks"] = int(sim_run.torque_qp.fallbacks)
        summary["qp_metric"] = sim_run.torque_qp.weighting  # "default" resolved for the law
    print(json.dumps(summary, indent=2) if args.json else format_table(summary,
                                                                    scenario.nominal))
    return 0


def _stretch(retimed) -> dict:
    """The retiming's figures for the summary (none without time scaling)."""
    if retimed is None:
        return {}
    return dict(stretch=retimed.stretch, path_duration=retimed.original_duration,
                retimed_duration=retimed.duration, torque_margin=retimed.margin,
                time_scaling_summary=retimed.summary())


def joint_names(text: str) -> list[str]:
    """`--joints`: comma-separated names, none empty or repeated."""
    names = [name.strip() for name in text.split(",")]
    if not all(names) or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected distinct joint names separated by commas, "
                                         f"got {text!r}")
    return names


def xacro_arg(text: str) -> tuple[str, str]:
    """`--xacro-arg NAME:=VALUE`, as xacro's own command line takes it."""
    name, sep, value = text.partition(":=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME:=VALUE, got {text!r}")
    return name.strip(), value


def format_table(summary: dict, model) -> str:
    """Per-joint errors and torques, then the scalar metrics."""
    qp = f", torque QP {summary['torque_qp']}" if summary["torque_qp"] else ""
    if summary.get("qp_metric", summary["torque_qp"]) != summary["torque_qp"]:
        qp += f" ({summary['qp_metric']})"
    lines = [f"{summary['controller']} on {summary['scenario']} ({summary['robot']}, "
             f"{summary['duration']:g} s{qp}; standard motion at {summary['motion_scale']:.3g} "
             f"of its size, payload {summary['payload_mass']:.3g} kg)"]
    if "stretch" in summary:
        lines.append(summary["time_scaling_summary"])
    lines.append("")
    header = f"{'joint':<26}" + "".join(f"{i + 1:>10}" for i in range(model.n))
    lines.append(header)
    for key, label in (("rms_error_per_joint", "rms error [rad]"),
                       ("max_error_per_joint", "max error [rad]"),
                       ("max_abs_torque_per_joint", "max |tau| [N m]")):
        lines.append(f"{label:<26}" + "".join(f"{x:>10.3g}" for x in summary[key]))
    lines.append("")
    for key, unit in (("rms_error", "rad"), ("max_error", "rad"), ("final_rms_error", "rad"),
                      ("max_abs_torque", "N m"), ("limit_violations", "samples"),
                      ("saturation_time", "s"), ("qp_fallbacks", "steps")):
        if key in summary:
            value = summary[key]
            text = f"{value:d}" if isinstance(value, (int, np.integer)) else f"{value:.4g}"
            lines.append(f"{key:<26}{text} {unit}")
    return "\n".join(lines)
