"""param_numbers without processes: the rule text parses back to exactly the rule, a range
is offered only for a closed rule, violations are exactly the rule's, integers become doubles.
(The nodes over real services: test/ros/test_integer_parameters.py.)"""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st
from torque_control.value_rules import Bounds
from torque_control_ros.param_numbers import as_doubles, is_number

finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(lower=finite, width=st.floats(0.0, 1e6), inclusive=st.booleans(), inf=st.booleans())
def test_rule_text_round_trips(lower, width, inclusive, inf):
    bounds = Bounds(lower, math.inf if inf else lower + width, inclusive)
    assert Bounds.parse(bounds.text()) == bounds


@given(lower=finite, width=st.floats(0.0, 1e3), inclusive=st.booleans(), x=finite)
def test_violation_is_exactly_the_rule(lower, width, inclusive, x):
    bounds = Bounds(lower, lower + width, inclusive)
    ok = (x >= lower if inclusive else x > lower) and x <= lower + width
    assert (bounds.violation("p", x) is None) == ok
    assert (bounds.violation("p", [lower + width, x]) is None) == ok
    at_lower = bounds.violation("p", lower)
    assert (at_lower is None) == inclusive
    if not inclusive:
        assert at_lower.startswith(f"p: must be > {float(lower)!r} and <= ")


def test_non_numbers_are_left_to_the_type_checks():
    assert Bounds(0.0).violation("p", "stiff") is None
    assert Bounds(0.0).violation("p", [1.0, "x"]) is None
    assert Bounds(0.0).violation("p", True) is None


def test_integers_become_doubles_and_nothing_else_changes():
    assert as_doubles(1) == 1.0 and isinstance(as_doubles(1), float)
    assert as_doubles([1, 2.5]) == [1.0, 2.5]
    assert all(isinstance(x, float) for x in as_doubles([1, 2]))
    for other in (True, "1", [True, 1], [], None, 2.5):
        assert as_doubles(other) == other
    assert is_number(1.0) and is_number([1.0, 2.0])
    assert not any(is_number(x) for x in (1, [1, 2], [], "1.0", True))
