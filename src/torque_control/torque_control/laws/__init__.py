"""Registry of control laws (one module per law, each registered with `@register`)."""

from __future__ import annotations

import importlib
import pkgutil

from ..errors import TorqueControlError
from .base import ControlLaw

# The single list parameter validation, CLI and docs read; in the order of the modules
# (every public one of this package, imported by `_load`).
LAWS: dict[str, type[ControlLaw]] = {}



def register(cls: type[ControlLaw]) -> type[ControlLaw]:
    LAWS[cls.name] = cls
    return cls


def _load() -> None:
    for info in pkgutil.iter_modules(__path__):
        if not info.name.startswith("_") and info.name != "base":
            importlib.import_module(f"{__name__}.{info.name}")


def law_names() -> list[str]:
    return list(LAWS)


def law_class(name: str) -> type[ControlLaw]:
    try:
        return LAWS[name]
    except KeyError:
        raise TorqueControlError(
            f"unknown controller {name!r}; valid names: {', '.join(LAWS)}") from None


def gains_class(name: str):
    return law_class(name).Gains


def make_law(name: str, model, gains=None, friction=None) -> ControlLaw:
    """The law `name` on `model` with `gains` (default its own) and `friction` (the model's
    tau_f^, a `friction.JointFriction`; None: none); raises TorqueControlError for an unknown
    name (listing the valid ones), GainError for gains failing `validate(n)`."""
    return law_class(name)(model, gains, friction)


_load()
