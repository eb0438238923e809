"""trajectory_settings: one reason per bad value (the node's, at start and live), and the
table's markdown names every setting once."""

import re

import pytest
from torque_control import trajectory_settings as table
from torque_control.errors import TorqueControlError
from torque_control_runs import parameters_doc


@pytest.mark.parametrize("name, value, reason", [
    ("motion", "jump", "motion: unknown motion 'jump'; valid names: sinusoid, waypoints, hold"),
    ("time_scaling", "fast", "time_scaling: unknown 'fast'; valid names: none, limits"),
    ("time_scaling.torque_margin", 0.0, "time_scaling.torque_margin: must be > 0.0 and <= 1.0"),
    ("time_scaling.switch_lead", 61.0, "time_scaling.switch_lead: must be >= 0.001 and <= 60.0"),
    ("duration", True, "duration: must be a number"),
    ("sample_dt", 0.0, "sample_dt: must be >= 0.0001 and <= 10.0, got 0.0"),
    ("torque_limits", [1.0, -1.0, 1.0], "torque_limits: expected 1 or 7 finite values"),
    ("torque_limits", [0.0], "torque_limits: must be > 0.0"),
    ("sinusoid.center", [float("nan")], "sinusoid.center: must be finite"),
    ("waypoints.times", [-0.5, 1.0], "waypoints.times: must be >= 0.0"),
    ("joints", "lbr_iiwa_joint_1", "joints: must be a list of strings"),
    ("wait_for_recorder", 1, "wait_for_recorder: must be true or false"),
])
def test_a_bad_value_is_refused_naming_the_setting(name, value, reason):
    with pytest.raises(TorqueControlError, match="^" + re.escape(reason)):
        table.check({name: value}, 7)


def test_good_values_pass_as_the_core_uses_them():
    out = table.check({"time_scaling": "limits", "duration": 4, "torque_limits": [10, 20.0],
                       "joints": ["a", "b"], "unknown.name": 1}, 2)
    assert out == {"time_scaling": "limits", "duration": 4.0, "torque_limits": (10.0, 20.0),
                   "joints": ["a", "b"]}


def test_markdown_has_one_row_per_setting():
    rows = [line for line in parameters_doc.table("trajectory", table.TRAJECTORY)
            if line.startswith("| `")]
    assert [row.split("`")[1] for row in rows] == [s.name for s in table.TRAJECTORY]
    assert set(table.LIVE) == {"time_scaling", "time_scaling.torque_margin",
                               "time_scaling.switch_lead"}
