"""`torque-control sim --time-scaling limits [--time-scaling-margin M]`, run as a user runs it:
the run follows the retimed motion and reports the stretch; bad values are one line, exit 2."""

import json
import os
import subprocess
import sys

import pytest


def _sim(*args, timeout=120):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([sys.executable, "-m", "torque_control_ros.cli", "sim",
                           "--controller", "computed_torque", "--scenario", "saturation",
                           *args], env=env, capture_output=True, text=True, timeout=timeout)


def _one_line_error(out, *expected):
    assert out.returncode == 2, out.stderr
    error = [line for line in out.stderr.splitlines() if "error:" in line]
    assert len(error) == 1 and "Traceback" not in out.stderr, out.stderr
    for word in expected:
        assert word in error[0], error[0]


def test_limits_retimes_and_reports_the_stretch():
    out = _sim("--duration", "1", "--time-scaling", "limits", "--time-scaling-margin", "0.95",
               "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["time_scaling"] == "limits" and summary["torque_margin"] == 0.95
    assert summary["path_duration"] == 1.0
    assert summary["stretch"] > 1.0
    assert summary["retimed_duration"] == pytest.approx(summary["stretch"] * 1.0)
    # within 0.95 of the limits, the exact model's feedforward never saturates
    assert summary["saturation_time"] == 0.0 and summary["rms_error"] < 1e-3
    table = _sim("--duration", "1", "--time-scaling", "limits", "--time-scaling-margin",
                 "0.95")
    assert table.returncode == 0, table.stderr
    assert (f"time scaling: stretch {summary['stretch']:.3g} (1.0 s -> "
            f"{summary['retimed_duration']:.1f} s), torque margin 0.95") in table.stdout
    assert summary["time_scaling_summary"] in table.stdout


def test_none_is_the_default_and_reports_no_stretch():
    out = _sim("--duration", "0.2", "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["time_scaling"] == "none" and "stretch" not in summary


def test_a_path_infeasible_at_rest_is_one_line():
    # `saturation` puts the iiwa's joint 2 gravity torque at 0.92 of its limit (at 2.9 s of
    # the path): no timing keeps it within the default margin 0.8
    _one_line_error(_sim("--duration", "5", "--time-scaling", "limits"),
                    "lbr_iiwa_joint_2", "gravity alone needs", "0.8 x its torque limit",
                    "path time", "q = [")


@pytest.mark.parametrize("args, expected", [
    (("--time-scaling", "fast"), ["'fast'", "none", "limits"]),
    (("--time-scaling", "limits", "--time-scaling-margin", "0"), ["(0, 1]", "got 0"]),
    (("--time-scaling", "limits", "--time-scaling-margin", "1.5"), ["(0, 1]", "got 1.5"]),
    (("--time-scaling", "limits", "--time-scaling-margin", "nan"), ["(0, 1]"]),
    (("--time-scaling", "limits", "--time-scaling-margin", "high"), ["(0, 1]", "'high'"]),
    (("--time-scaling-margin", "0.9"), ["--time-scaling-margin needs --time-scaling limits"]),
])
def test_bad_values_are_refused(args, expected):
    _one_line_error(_sim("--duration", "0.1", *args), *expected)
