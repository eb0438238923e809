"""Default gains designed from the model (docs/math.md section 11); each family designs its own."""

from __future__ import annotations

import numpy as np

from .design_basis import (BANDWIDTH, DAMPING, MAX_PAYLOAD_DISTANCE, PERIOD,
                           VELOCITY_MARGIN, DesignContext, Uncertainty)
from .gains import Gains
from .laws import gains_class, law_names

# the design's inputs, as its callers name them (design.Uncertainty, design.BANDWIDTH)
__all__ = ["BANDWIDTH", "DAMPING", "MAX_PAYLOAD_DISTANCE", "PERIOD", "VELOCITY_MARGIN",
           "DesignContext", "Uncertainty", "default_gains", "default_values"]


def default_gains(model, law: str, uncertainty: Uncertainty | None = None, trajectory=None,
                  dt: float = PERIOD, bandwidth: float = BANDWIDTH,
                  damping: float = DAMPING) -> Gains:
    """The gains of `law` for `model`, `uncertainty`, the design `trajectory` (default the
    standard sinusoid) and loop period `dt` [s] (docs/math.md section 11)."""
    context = DesignContext(model, uncertainty or Uncertainty(), trajectory, dt, bandwidth,
                            damping)
    return gains_class(law).design(model, context)


def default_values(model, uncertainty: Uncertainty | None = None, trajectory=None,
                   dt: float = PERIOD, laws=None) -> dict:
    """{"<law>.<gain>": value} of every law's designed gains (the controller's defaults), or
    of `laws` only."""
    values = {}
    for law in law_names() if laws is None else laws:
        for name, value in default_gains(model, law, uncertainty, trajectory, dt).as_dict() \
                .items():
            values[f"{law}.{name}"] = _plain(value)
    return values


def _plain(value):
    """A gain as a parameter value: Python floats (a list for per-joint), strings as is."""
    if isinstance(value, str):
        return value
    if isinstance(value, (tuple, list, np.ndarray)):
        return [float(x) for x in value]
    return float(value)
