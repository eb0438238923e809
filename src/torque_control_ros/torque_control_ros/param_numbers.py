"""Number parameters as a user types them, with bounds that say exactly what is enforced.

An integer where a double is declared is that double: `ros2 param set /controller blend_time 1`,
`-p duration:=10`, `blend_time: 1` in a params file, `[1, 2]` for a list of doubles. rclpy
(Jazzy) refuses an INTEGER for a DOUBLE-declared parameter before any on-set callback runs,
and applies parameter overrides at declaration without the pre-set callbacks. So:
- live sets: one pre-set callback per node converts INTEGER (INTEGER_ARRAY) to DOUBLE
  (DOUBLE_ARRAY) for the number parameters it declared;
- declaration: a dynamically typed probe declaration reads the override as given, then the
  parameter is declared for good with that value as doubles (ignore_override).

Bounds: a descriptor carries no FloatingPointRange. rclpy checks one before any callback, on
scalar doubles only, with its own message ("out of range Min: ..."), and it cannot say "> 0".
Every rule is in `additional_constraints` ("> 0.0 and <= 10.0"), and one on-set callback per
node enforces it on scalars and on every element of a list, with the core's message
(`torque_control.value_rules.Bounds`), so the node and the offline replay give one reason.
"""

from __future__ import annotations

import weakref

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter
from torque_control.value_rules import Bounds


def is_number(default) -> bool:
    """A double, or a non-empty list of doubles: the parameters whose integers are doubles."""
    if isinstance(default, float):
        return True
    return (isinstance(default, (list, tuple)) and len(default) > 0
            and all(isinstance(x, float) for x in default))


def as_doubles(value):
    """int -> float, list of ints and floats -> list of floats; anything else unchanged
    (numpy scalars and arrays count as their Python values)."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, (list, tuple)):
        items = list(value)
        if items and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in items):
            return [float(x) for x in items]
    return value


class _NodeNumbers:
    """The number parameters of one node, their bounds, and its two callbacks."""

    def __init__(self, node):
        self.names: set[str] = set()
        self.bounds: dict[str, Bounds] = {}
        node.add_pre_set_parameters_callback(self.pre_set)
        node.add_on_set_parameters_callback(self.on_set)

    def pre_set(self, params: list[Parameter]) -> list[Parameter]:
        return [Parameter(p.name, value=as_doubles(p.value)) if p.name in self.names
                and p.type_ in (Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY) else p
                for p in params]

    def on_set(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name in self.bounds:
                reason = self.bounds[p.name].violation(p.name, p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)


_NODES: "weakref.WeakKeyDictionary[object, _NodeNumbers]" = weakref.WeakKeyDictionary()


def numbers_of(node) -> _NodeNumbers:
    """The node's registry (its callbacks added on first use: rclpy concatenates the outputs
    of several pre-set callbacks, so there must be exactly one)."""
    if node not in _NODES:
        _NODES[node] = _NodeNumbers(node)
    return _NODES[node]


def declare_parameter(node, name: str, default, descriptor: ParameterDescriptor) -> Parameter:
    """node.declare_parameter, with integers taken as doubles and the bounds of
    `descriptor.additional_constraints` enforced (see the module docstring)."""
    registry = numbers_of(node)
    bounds = Bounds.parse(descriptor.additional_constraints)
    if is_number(default):
        registry.names.add(name)
        given = node.declare_parameter(name, default,
                                       ParameterDescriptor(dynamic_typing=True)).value
        node.undeclare_parameter(name)
        given = as_doubles(given)
        # Not numbers ("fast") for a statically typed one: declare from the override again,
        # for rclpy's own type error (declaring with the given value would take its type).
        ignore_override = is_number(given) or descriptor.dynamic_typing
        default = given if ignore_override else default
    else:
        ignore_override = False
    if bounds is not None:  # checked on the value as declared (1.0, not the override's 1)
        registry.bounds[name] = bounds
    return node.declare_parameter(name, default, descriptor, ignore_override=ignore_override)
