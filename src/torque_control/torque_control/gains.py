"""Gains: frozen dataclasses; `gain_field` metadata is the one source of ranges and help
(docs/math.md section 11)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import bounds
from .errors import GainError
from .value_rules import Bounds


@dataclass(frozen=True)
class FieldSpec:
    name: str
    default: object
    description: str
    lower: float
    upper: float
    lower_inclusive: bool
    per_joint: bool
    read_only: bool
    choices: tuple = ()  # non-empty: the value is one of these names (not a number)


def gain_field(default, description: str, *, lower: float = 0.0, upper: float = math.inf,
               lower_inclusive: bool = False, per_joint: bool = True, read_only: bool = False,
               choices: tuple = ()):
    """A gain: `default` (float, or tuple per joint), valid range (lower, upper]; with
    `choices`, one of those names."""
    if choices:
        if default not in choices:
            raise ValueError(f"default {default!r} not in {choices}")
        per_joint = False
    meta = dict(description=description, lower=lower, upper=upper,
                lower_inclusive=lower_inclusive, per_joint=per_joint, read_only=read_only,
                choices=tuple(choices))
    if isinstance(default, (list, tuple)):
        return dataclasses.field(default=tuple(float(x) for x in default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@dataclass(frozen=True)
class Gains:
    """Base class; subclasses are `@dataclass(frozen=True)` with `gain_field`s."""

    @classmethod
    def field_specs(cls) -> list[FieldSpec]:
        return [FieldSpec(f.name, f.default, f.metadata["description"], f.metadata["lower"],
                          f.metadata["upper"], f.metadata["lower_inclusive"],
                          f.metadata["per_joint"], f.metadata["read_only"],
                          f.metadata.get("choices", ()))
                for f in dataclasses.fields(cls)]

    def validate(self, n: int) -> "Gains":
        """Raise GainError naming the first wrong value and why; return self when valid."""
        for spec in self.field_specs():
            value = getattr(self, spec.name)
            if spec.choices:
                if value not in spec.choices:
                    raise GainError(f"{spec.name}: must be one of {', '.join(spec.choices)}, "
                                    f"got {value!r}")
                continue
            if isinstance(value, (str, bool)):
                raise GainError(f"{spec.name}: must be a number, got {value!r}")
            values = np.atleast_1d(np.asarray(value, dtype=float))
            if values.ndim != 1 or (values.size not in (1, n) if spec.per_joint
                                    else values.size != 1):
                want = f"a scalar or {n} values (one per joint)" if spec.per_joint else "a scalar"
                raise GainError(f"{spec.name}: expected {want}, got {values.size} values")
            if not np.all(np.isfinite(values)):
                raise GainError(f"{spec.name}: must be finite, got {value}")
            reason = Bounds(spec.lower, spec.upper, spec.lower_inclusive).violation(
                spec.name, value)
            if reason:
                raise GainError(reason)
        self._validate_structure(n)
        return self

    def _validate_structure(self, n: int) -> None:
        """Checks across fields (e.g. alpha < 1); subclasses override."""

    @classmethod
    def design_fields(cls, model, context) -> dict:
        """The fields this family designs from the model (cooperatively, through super())."""
        return {}

    @classmethod
    def design(cls, model, context) -> "Gains":
        """The gains designed for `model` (the class defaults where nothing is designed)."""
        return cls(**cls.design_fields(model, context))

    def vector(self, name: str, n: int) -> np.ndarray:
        """A per-joint field as an (n,) array."""
        return np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (n,)).copy()

    def replace(self, **changes) -> "Gains":
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise GainError(f"unknown gain(s) {sorted(unknown)} for {type(self).__name__}; "
                            f"gains are {[f.name for f in dataclasses.fields(self)]}")
        changes = {k: tuple(float(x) for x in v) if isinstance(v, (list, tuple, np.ndarray))
                   else v for k, v in changes.items()}
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_frequency(cls, w, zeta=1.0, inertia=1.0, **others) -> "Gains":
        """Gains with kp, kv from `pd_from_frequency(w, zeta, inertia)`, the rest as given."""
        kp, kv = pd_from_frequency(w, zeta, inertia)
        return cls(kp=kp, kv=kv, **others)


def pd_from_frequency(w, zeta=1.0, inertia=1.0) -> tuple:
    """Kp = m w^2, Kv = 2 zeta w m, w [rad/s]; m = 1 gives acceleration-level gains, the
    reference inertia [kg m^2] torque-level ones (docs/math.md section 11)."""
    w = np.asarray(w, dtype=float)
    zeta = np.asarray(zeta, dtype=float)
    inertia = np.asarray(inertia, dtype=float)
    kp, kv = inertia * w ** 2, 2.0 * zeta * w * inertia
    as_value = (lambda x: float(x)) if kp.ndim == 0 and kv.ndim == 0 else (
        lambda x: tuple(float(y) for y in np.broadcast_to(x, np.broadcast(kp, kv).shape)))
    return as_value(kp), as_value(kv)


@dataclass(frozen=True)
class AccelerationPDGains(Gains):
    """y = a_d + Kv ed + Kp e of the inverse dynamics laws (class default w = 20 rad/s, zeta =
    1)."""

    kp: float | tuple = gain_field(400.0, "Kp = w^2, position gain [1/s^2]")
    kv: float | tuple = gain_field(40.0, "Kv = 2 zeta w, velocity gain [1/s]")

    @classmethod
    def design_fields(cls, model, context) -> dict:
        kp, kv = pd_from_frequency(np.full(model.n, context.bandwidth), context.damping)
        return {**super().design_fields(model, context), "kp": kp, "kv": kv}


@dataclass(frozen=True)
class TorquePDGains(Gains):
    """Torque-level Kp = m_ref w^2, Kv = 2 zeta w m_ref per joint (docs/math.md section 11);
    the class default is a unit inertia."""

    kp: float | tuple = gain_field(400.0, "Kp, position gain [N m/rad or N/m]")
    kv: float | tuple = gain_field(40.0, "Kv, velocity gain [N m s/rad or N s/m]")

    @classmethod
    def design_fields(cls, model, context) -> dict:
        """w lowered where dt lambda_max(M^-1 Kv) along the design motion would pass
        VELOCITY_STEP_LIMIT (docs/math.md section 11)."""
        inertia = bounds.reference_inertia(model)
        w = context.bandwidth
        step = context.dt * velocity_gain_per_inertia(model, context.samples[0],
                                                      2.0 * context.damping * w * inertia)
        if step > VELOCITY_STEP_LIMIT:
            w *= VELOCITY_STEP_LIMIT / step
        kp, kv = pd_from_frequency(np.full(model.n, w), context.damping, inertia)
        return {**super().design_fields(model, context), "kp": kp, "kv": kv}


# dt lambda_max(M^-1 Kv) of a torque-level velocity gain: the sampled velocity loop's pole is
# 1 - that, unstable past 2; the Jaco's designed Kv reached 2.56 at its start pose (M's
# coupling: its smallest eigenvalue 9e-5 kg m^2 under diagonal entries of 8e-4 and more)
VELOCITY_STEP_LIMIT = 1.5


def velocity_gain_per_inertia(model, positions, kv, samples: int = 100) -> float:
    """max over `samples` of the positions of lambda_max(M(q)^-1 diag(kv)) [1/s]."""
    kv_sqrt = np.sqrt(np.asarray(kv, dtype=float))
    worst = 0.0
    for q in positions[np.linspace(0, len(positions) - 1, samples).astype(int)]:
        S = kv_sqrt[:, None] * np.linalg.inv(model.mass_matrix(q)) * kv_sqrt[None, :]
        worst = max(worst, float(np.linalg.eigvalsh(S)[-1]))
    return worst
