"""What a number setting must be: its bounds (one rule, one message, everywhere) and the
reading of a value as a number or numbers (bools and strings are not numbers)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from .errors import GainError, TorqueControlError

_RULE = re.compile(r"^(>=|>) (\S+) and <= (\S+)$")


@dataclass(frozen=True)
class Bounds:
    """lower < x (or lower <= x with lower_inclusive) and x <= upper."""

    lower: float
    upper: float = math.inf
    lower_inclusive: bool = True

    def text(self) -> str:
        """The rule, with the bounds in Python's shortest round-trip form."""
        op = ">=" if self.lower_inclusive else ">"
        return f"{op} {float(self.lower)!r} and <= {float(self.upper)!r}"

    @classmethod
    def parse(cls, text: str) -> "Bounds | None":
        """The rule `text()` wrote, else None."""
        match = _RULE.match(text)
        if not match:
            return None
        return cls(float(match[2]), float(match[3]), match[1] == ">=")

    def holds(self, x: float) -> bool:
        low_ok = x >= self.lower if self.lower_inclusive else x > self.lower
        return low_ok and x <= self.upper

    def violation(self, name: str, value) -> str | None:
        """The reason `value` (number or numbers) breaks the rule, else None. Non-numbers
        pass: their type is another check's."""
        numbers = value if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else [value]
        if hasattr(numbers, "tolist"):
            numbers = np.atleast_1d(numbers).tolist()
        if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in numbers):
            return None
        if all(self.holds(x) for x in numbers):
            return None
        shown = value if isinstance(value, (int, float)) else list(numbers)
        return f"{name}: must be {self.text()}, got {shown}"


def number_or_numbers(name: str, value):
    """A parameter value as float or tuple of floats; anything else (a bool, an array with a
    bool: bools are not numbers) is a GainError."""
    bad = GainError(f"{name}: must be a number or an array of numbers, got {value!r}")
    if isinstance(value, (bool, np.bool_, str)) or value is None:
        raise bad
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    try:
        items = list(value)
    except TypeError:
        raise bad from None
    if any(isinstance(x, (bool, np.bool_, str)) for x in items) or getattr(
            value, "dtype", None) == np.bool_:
        raise bad
    try:
        return tuple(float(x) for x in items)
    except (TypeError, ValueError):
        raise bad from None


def joint_vector(name: str, value, n: int) -> np.ndarray:
    """A per-joint value: 1 (for every joint) or n finite values."""
    values = np.asarray(number_or_numbers(name, value), dtype=float).ravel()
    if values.size not in (1, n) or not np.all(np.isfinite(values)):
        raise TorqueControlError(f"{name}: expected 1 or {n} finite values, got "
                                 f"{values.tolist()}")
    return np.broadcast_to(values, (n,)).copy()
