"""Scenarios, how the plant's truth differs from the nominal model (docs/math.md section 15):
nominal, payload, inertia_error, friction, disturbance, saturation; `build_scenario(name,
robot)` gives the nominal model, truth, plant options and stated uncertainty."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from torque_control import bounds
from torque_control.design import Uncertainty
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.trajectories import standard_sinusoid

from .effects import Friction, TorquePulses
from .plant import PyBulletPlant

PAYLOAD_MASS = 3.0                 # [kg], or less on an arm that holds less (`payload_mass`)
PAYLOAD_FRACTION = 0.5             # of the most the arm holds statically
PAYLOAD_COM = (0.0, 0.0, 0.05)     # [m] in the last joint's frame
INERTIA_SCALE_RANGE = (0.8, 1.2)
# Friction per joint scales with its reference inertia m_ref (`bounds.reference_inertia`):
# friction explicit in v is stable only while dt (d tau_f / dv) / M_ii < 2, and the iiwa's
# wrist has M_77 = 1e-3 kg m^2.
FRICTION_VISCOUS_RATE = 2.0        # [1/s]: b = m_ref * this
FRICTION_COULOMB_ACCELERATION = 5.0  # [rad/s^2]: f_c = m_ref * this
FRICTION_SMOOTHING = 0.05          # [rad/s]
DISTURBANCE_ACCELERATION = 30.0    # [rad/s^2] a pulse's torque is up to M_ii times this
# The limit keeps the peak gravity torque (below it the arm cannot hold itself up and falls
# to the stops) plus this fraction of what the motion needs beyond it.
SATURATION_DYNAMIC_FRACTION = 0.3
SATURATED_JOINTS = 2


@dataclass
class Scenario:
    name: str
    description: str
    nominal: RobotModel          # the controller's model
    truth: RobotModel            # what the plant simulates
    torque_limits: np.ndarray    # [N m], symmetric
    friction: Friction | None
    disturbance: TorquePulses | None
    uncertainty: Uncertainty     # what the controller is told (torque_control.design)

    def make_plant(self, dt: float = 1e-3, gui: bool = False, noise=None) -> PyBulletPlant:
        """`noise`: an `effects.MeasurementNoise` on the measured state, or None."""
        return PyBulletPlant(self.truth, dt, self.torque_limits, self.friction,
                             self.disturbance, gui, noise=noise)


@dataclass(frozen=True)
class _Spec:
    description: str
    build: Callable[[RobotModel, int], dict]  # (nominal, seed) -> Scenario fields


def _nominal(model, seed):
    return {}


def _payload(model, seed, mass=None, nominal=None):
    """The payload on `model` (the truth so far), sized on `nominal` (default `model`)."""
    mass = payload_mass(nominal or model) if mass is None else mass
    return dict(truth=model.with_payload(mass, PAYLOAD_COM),
                uncertainty=Uncertainty(payload_mass=(0.0, mass), payload_com=PAYLOAD_COM))


def payload_mass(model: RobotModel) -> float:
    """[kg] min(PAYLOAD_MASS, PAYLOAD_FRACTION of the most the arm holds statically at PAYLOAD_COM
    along the standard motion); raises TorqueControlError where it holds none."""
    unit = model.with_payload(1.0, PAYLOAD_COM)
    trajectory = standard_sinusoid(model)
    holdable, joint = np.inf, 0
    for t in np.arange(0.0, trajectory.duration, 0.05):
        q = trajectory.sample(t)[0]
        gravity = model.gravity(q)
        per_kg = np.abs(unit.gravity(q) - gravity)
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(per_kg > 1e-12, (model.limits.effort - np.abs(gravity)) / per_kg,
                            np.inf)
        if room.min() < holdable:
            holdable, joint = float(room.min()), int(np.argmin(room))
    if not holdable > 0.0:
        raise TorqueControlError(
            f"payload: the arm holds no payload within its torque limits along the standard "
            f"motion (joint {model.joint_names[joint]})")
    return min(PAYLOAD_MASS, PAYLOAD_FRACTION * holdable)


def _inertia_error(model, seed):
    factors = np.random.default_rng(seed).uniform(*INERTIA_SCALE_RANGE, model.n)
    return dict(truth=model.with_inertia_scale(factors),
                uncertainty=Uncertainty(inertia_scale=INERTIA_SCALE_RANGE))


def _friction(model, seed):
    """The controller is told the friction is up to the truth's (its model has none)."""
    m_ref = bounds.reference_inertia(model)
    viscous, coulomb = FRICTION_VISCOUS_RATE * m_ref, FRICTION_COULOMB_ACCELERATION * m_ref
    return dict(friction=Friction(viscous, coulomb, FRICTION_SMOOTHING),
                uncertainty=Uncertainty(viscous=tuple(viscous.tolist()),
                                        coulomb=tuple(coulomb.tolist())))


def _disturbance(model, seed):
    inertia = np.diag(model.mass_matrix(standard_sinusoid(model).q0))
    return dict(disturbance=TorquePulses(model.n, DISTURBANCE_ACCELERATION * inertia, seed))


def _saturation(model, seed):
    peak, gravity_peak = required_torque_peaks(model)
    limits = model.limits.effort.copy()
    loaded = np.argsort(peak)[-SATURATED_JOINTS:]
    limits[loaded] = (gravity_peak + SATURATION_DYNAMIC_FRACTION * (peak - gravity_peak))[loaded]
    return dict(torque_limits=limits)


SCENARIOS: dict[str, _Spec] = {
    "nominal": _Spec("exact model", _nominal),
    "payload": _Spec(f"unknown payload at the flange ({PAYLOAD_MASS:g} kg, or half of what the "
                     "arm holds)", _payload),
    "inertia_error": _Spec("link masses and inertias off by up to 20 %", _inertia_error),
    "friction": _Spec("unmodelled viscous + Coulomb joint friction", _friction),
    "disturbance": _Spec("unmodelled external torque pulses", _disturbance),
    "saturation": _Spec(f"torque limits below the peak on the {SATURATED_JOINTS} most loaded"
                        " joints (gravity + 30 % of the rest)", _saturation),
}


def scenario_names() -> list[str]:
    return list(SCENARIOS)


def required_torque_peaks(model: RobotModel, duration: float = 10.0, dt: float = 1e-2):
    """(max_t |tau(t)|, max_t |g(q_d(t))|) [N m] per joint, tau = M a_d + C v_d + g(q_d)."""
    trajectory = standard_sinusoid(model, duration)
    samples = [trajectory.sample(t) for t in np.arange(0.0, duration, dt)]
    return (np.max([np.abs(model.inverse_dynamics(*x)) for x in samples], axis=0),
            np.max([np.abs(model.gravity(x[0])) for x in samples], axis=0))


# A combined scenario's parts are built in this order: a payload goes on the scaled links.
_COMBINED_ORDER = ("inertia_error", "payload", "friction", "disturbance", "saturation")


def scenario_parts(name: str) -> list[str]:
    """The scenarios `name` combines ("payload+friction"; a single name is itself). Raises
    TorqueControlError for an unknown part (with the valid names), a repeated one, or
    `nominal` in a combination."""
    parts = name.split("+") if isinstance(name, str) else [name]
    for part in parts:
        if part not in SCENARIOS:
            raise TorqueControlError(f"unknown scenario {part!r}; valid names: "
                                     f"{', '.join(SCENARIOS)} (combined with +, e.g. "
                                     "payload+friction)")
    if len(parts) > 1 and ("nominal" in parts or len(set(parts)) != len(parts)):
        raise TorqueControlError(f"scenario {name!r}: combine distinct scenarios other than "
                                 "nominal, e.g. payload+friction")
    return parts


def build_scenario(name: str, robot: str | RobotModel = "iiwa", seed: int = 0,
                   payload: float | None = None) -> Scenario:
    """The scenario `name` on a robot (name, URDF path or model); `seed` draws the random parts,
    `payload` [kg] replaces `payload_mass(robot)`. `name` may combine scenarios with + (each
    part's truth, friction, disturbance, limits and stated uncertainty together). Raises
    TorqueControlError for an unknown name, a payload for another scenario or not > 0 kg."""
    parts = scenario_parts(name)
    if payload is not None and "payload" not in parts:
        raise TorqueControlError(f"a payload mass applies to the payload scenario only, not "
                                 f"to {name!r}")
    nominal = robot if isinstance(robot, RobotModel) else RobotModel.from_urdf(robot)
    fields = dict(truth=nominal, torque_limits=nominal.limits.effort.copy(), friction=None,
                  disturbance=None, uncertainty=Uncertainty())
    told = {}
    for part in sorted(parts, key=lambda p: (_COMBINED_ORDER + ("nominal",)).index(p)):
        built = (_payload(fields["truth"], seed, payload, nominal) if part == "payload" else
                 SCENARIOS[part].build(nominal, seed))  # (inertia_error comes first)
        unc = built.pop("uncertainty", None)
        if unc is not None:  # what each part tells the controller
            told.update({k: getattr(unc, k) for k in unc.__dataclass_fields__
                         if getattr(unc, k) != getattr(Uncertainty(), k)})
        fields.update(built)
    fields["uncertainty"] = Uncertainty(**told)
    description = " + ".join(SCENARIOS[p].description for p in parts)
    return Scenario(name, description, nominal, **fields)
