"""`torque-control excitation --robot R --duration 30 --out traj.yaml`: an excitation
trajectory for identification (a Fourier series per joint, `torque_control.excitation`),
for `sim --excitation traj.yaml` (docs/identify.md)."""

from __future__ import annotations

import numpy as np
import yaml

from torque_control import excitation
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel

from torque_control_runs.cli_args import MAX_SEED, integer, number, output_file


def add_arguments(parser) -> None:
    parser.add_argument("--robot", default="iiwa", metavar="ROBOT",
                        help="iiwa, panda or a URDF path (default: %(default)s)")
    parser.add_argument("--duration", type=number(1.0, 3600.0, unit="s"), default=30.0,
                        metavar="S", help="whole periods of --period (default: %(default)s s)")
    parser.add_argument("--period", type=number(1.0, 600.0, unit="s"),
                        default=excitation.DEFAULT_PERIOD, metavar="S",
                        help="period T of the series (default: %(default)s s)")
    parser.add_argument("--harmonics", type=integer(2, 20), default=excitation.DEFAULT_HARMONICS,
                        metavar="L", help="harmonics per joint (default: %(default)s)")
    parser.add_argument("--margin", type=number(0.0, 1.0, lower_inclusive=False),
                        default=excitation.DEFAULT_MARGIN, metavar="M",
                        help="fraction of the position range, velocity and torque limits the "
                             "motion may use (nominal model; default: %(default)s)")
    parser.add_argument("--iterations", type=integer(1, 1000), default=60, metavar="K",
                        help="SLSQP iterations at most (default: %(default)s)")
    parser.add_argument("--seed", type=integer(0, MAX_SEED), default=0,
                        help="seed of the random start (default: %(default)s)")
    parser.add_argument("--out", required=True, metavar="traj.yaml",
                        help="the excitation written (YAML)")


def periods_of(duration: float, period: float) -> int:
    """Whole periods in `duration`; refused when it is not a multiple of the period."""
    count = int(round(duration / period))
    if count < 1 or abs(count * period - duration) > 1e-9 * duration:
        raise TorqueControlError(f"--duration {duration:g} s must be a whole number of "
                                 f"--period {period:g} s")
    return count


def run(args) -> int:
    if not args.out.endswith((".yaml", ".yml")):
        raise TorqueControlError(f"--out {args.out}: expected a .yaml file")
    output_file(args.out, "--out")
    count = periods_of(args.duration, args.period)
    model = RobotModel.from_urdf(args.robot)
    traj, cond = excitation.optimise_excitation(
        model, args.period, count, args.harmonics, args.margin, seed=args.seed,
        max_iterations=args.iterations)
    document = dict(traj.as_dict(), robot=args.robot, joints=list(model.joint_names),
                    condition_number=cond, margin=args.margin)
    with open(args.out, "w", encoding="utf-8") as f:
        f.write("# torque-control excitation: q_i(t) = c_i + sum_l a_il/(w l) sin(w l t) - "
                "b_il/(w l) cos(w l t), w = 2 pi / period,\n# at rest at q_start at t = 0 and "
                "after each period (torque_control.excitation)\n")
        yaml.safe_dump(document, f, sort_keys=False, default_flow_style=None, width=100)
    peak = np.max([np.abs(traj.sample(t)[1]) for t in np.linspace(0, args.period, 501)], axis=0)
    print(f"excitation: {count} x {args.period:g} s, {args.harmonics} harmonics, condition "
          f"number of the base regressor {cond:.3g}; peak |v| / limit "
          f"{np.max(peak / model.limits.velocity):.2f}; wrote {args.out}")
    return 0


def load(path: str, model) -> excitation.FourierExcitation:
    """An excitation file for `model` (its joints). Raises TorqueControlError: unreadable,
    not an excitation, other joints."""
    try:
        with open(path, encoding="utf-8") as f:
            document = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise TorqueControlError(f"{path}: cannot read the excitation: "
                                 f"{str(exc).splitlines()[0]}") from None
    traj = excitation.FourierExcitation.from_dict(document)
    joints = document.get("joints")
    if joints is not None and list(joints) != list(model.joint_names):
        raise TorqueControlError(f"{path}: excitation for joints {joints}, the robot has "
                                 f"{list(model.joint_names)}")
    return traj
