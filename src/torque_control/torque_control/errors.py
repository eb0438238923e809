"""Errors the user can act on: each carries a one-line message, shown without a traceback."""


class TorqueControlError(ValueError):
    """Base of every user-facing error of the project (bad robot, bad gains, bad input)."""


class ModelError(TorqueControlError):
    """A URDF that cannot be loaded, an unknown joint, a missing limit."""


class GainError(TorqueControlError):
    """A gain set that violates the law's assumptions (not positive definite, wrong size)."""
