"""`sim --params-file FILE --set NAME=VALUE`: the controller node's settings, by the same names,
checked by the same core function (`controller_settings`), for the law and the torque QP that
`sim` runs.

A params file is the one the node loads: its `controller` section (`/controller`, or the
`--node` given) is read, a name the node does not declare is refused with the closest one,
and a node setting `sim` has no use for (topics, timeouts, the state guard: the harness runs
the law and the QP only) is named in one note line. `--set` comes after the file; there such
a setting is refused, since asking for it would change nothing. Then the explicit options:
`--controller` over `controller_type`, `--torque-qp`/`--qp-solver` over `torque_qp.*`.
"""

from __future__ import annotations

from dataclasses import dataclass

import yaml
from torque_control import settings
from torque_control.validated_settings import controller_settings
from torque_control.design import default_values
from torque_control.errors import TorqueControlError
from torque_control.gain_limits import GainLimits
from torque_control.laws import law_class

from . import params_file

# What the harness runs: the law, its gains, and the torque QP after it
USED = ("controller_type", "torque_qp.enabled", "torque_qp.weighting", "torque_qp.solver",
        "friction.viscous", "friction.coulomb", "friction.smoothing")


@dataclass(frozen=True)
class SimSettings:
    controller: str
    gains: dict          # the law's fields given in the file or by --set: {field: value}
    torque_qp: str | None  # the weighting, or None (the actuators clip)
    qp_solver: str
    ignored: tuple = ()  # node settings of the file that sim does not use
    friction: object = None  # the model's JointFriction, or None


def add_arguments(parser) -> None:
    parser.add_argument("--params-file", metavar="FILE",
                        help="the controller node's ROS 2 params file: its gains and torque "
                             "QP settings (the same YAML the node loads)")
    parser.add_argument("--set", metavar="NAME=VALUE", action="append", default=[],
                        help="a controller setting by its parameter name, e.g. "
                             "computed_torque.kp=900 or torque_qp.weighting=identity "
                             "(repeatable; after --params-file; docs/parameters.md)")


def resolve(args, model, torque_limits, node: str = "/controller") -> SimSettings:
    """The law, its given gains and the QP from the file, `--set` and the options; raises
    TorqueControlError (one line) for an unknown name or a value the node would refuse."""
    given, ignored = {}, []
    if args.params_file:
        sections = params_file.read(args.params_file)
        for section in params_file.sections_of(sections, node):
            for name, value in sections[section].items():
                _known(name, f"params file {args.params_file}: {section}: ")
                if _used(name):
                    given[name] = value
                else:
                    ignored.append(name)
    for item in args.set:
        name, value = _parse(item)
        _known(name, "--set ")
        if not _used(name):
            raise TorqueControlError(f"--set {name}: a controller node setting that sim does "
                                     "not use (sim runs the law and the torque QP only)")
        given[name] = value
    if getattr(args, "controller", None):
        given["controller_type"] = args.controller
    if getattr(args, "torque_qp", None):
        given.update({"torque_qp.enabled": True, "torque_qp.weighting": args.torque_qp})
    if getattr(args, "qp_solver", None):
        given["torque_qp.solver"] = args.qp_solver
    law = settings.BY_NAME["controller_type"].check(
        given.get("controller_type", settings.BY_NAME["controller_type"].default))
    # only the law sim runs is designed (all seven: 0.37 s a run on the iiwa) and checked
    values = {**default_values(model, laws=(law,)), "torque_limits": list(torque_limits),
              **given}
    checked = controller_settings(values, model.n)  # the node's own rules, reasons and all
    GainLimits.from_model(model, checked.control_period).check(law, law_class(law),
                                                               checked.gains[law], model.n)
    prefix = f"{law}."
    gains = {k[len(prefix):]: checked.gains[law].as_dict()[k[len(prefix):]]
             for k in given if k.startswith(prefix)}
    return SimSettings(law, gains, checked.qp_weighting if checked.qp_enabled else None,
                       checked.qp_solver, tuple(ignored), checked.friction)


def _parse(item: str) -> tuple[str, object]:
    name, sep, text = item.partition("=")
    if not sep or not name:
        raise TorqueControlError(f"--set {item!r}: expected NAME=VALUE")
    try:
        return name.strip(), yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise TorqueControlError(f"--set {name}: the value is not YAML: "
                                 f"{str(exc).splitlines()[0]}") from None


def _known(name: str, where: str) -> None:
    known = (*settings.BY_NAME, *settings.OTHER_NODE_PARAMETERS)
    if name not in known:
        raise TorqueControlError(f"{where}{name}: unknown parameter"
                                 f"{params_file.did_you_mean(name, known)}")


def _used(name: str) -> bool:
    return name in USED or settings.is_gain(name)
