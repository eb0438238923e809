"""`torque-control bringup --time-scaling limits [--time-scaling-margin M]` passes them to the
trajectory node: it sends the retimed motion (its stretch line on bringup's output), refuses a
margin no timing meets (bringup exits 2 with its reason), and bad values are one line."""

import os
import re
import subprocess
import sys

import pytest
import yaml
from torque_control_sim.scenarios import build_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "config", "sim.yaml")


def bringup(*args, timeout=240):
    cmd = [sys.executable, "-m", "torque_control_ros.cli", "bringup", *args]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=os.environ.copy(),
                          timeout=timeout)


@pytest.fixture(scope="module")
def saturation_config(tmp_path_factory):
    """config/sim.yaml on the `saturation` plant, the trajectory node told its limits."""
    with open(CONFIG) as f:
        config = yaml.safe_load(f)
    limits = build_scenario("saturation", "iiwa").torque_limits.tolist()
    config["plant"]["ros__parameters"]["scenario"] = "saturation"
    config["trajectory"]["ros__parameters"]["torque_limits"] = limits
    config["controller"]["ros__parameters"]["torque_limits"] = list(limits)  # no YAML alias
    path = tmp_path_factory.mktemp("bringup") / "saturation.yaml"
    path.write_text(yaml.safe_dump(config))
    return str(path)


def test_limits_retimes_the_motion(ros_domain, saturation_config):
    out = bringup("--config", saturation_config, "--no-record", "--duration", "0.5",
                  "--time-scaling", "limits", "--time-scaling-margin", "0.95")
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    match = re.search(r"time scaling: stretch ([\d.]+) \(10\.0 s -> ([\d.]+) s\), torque "
                      r"margin 0\.95", text)
    assert match, text
    assert float(match.group(1)) > 1.05
    assert "bringup: reached 0.5 s of sim time" in text and "Traceback" not in text, text


def test_a_margin_no_timing_meets_stops_bringup_with_the_reason(ros_domain,
                                                                  saturation_config):
    out = bringup("--config", saturation_config, "--no-record", "--duration", "0.5",
                  "--time-scaling", "limits")
    assert out.returncode == 2, out.stdout + out.stderr
    error = [line for line in out.stderr.splitlines() if "bringup: error:" in line]
    assert len(error) == 1, out.stderr
    assert "trajectory exited at start with 2" in error[0]
    assert "no timing keeps lbr_iiwa_joint_2 within 0.8 x its torque limit" in error[0]


@pytest.mark.parametrize("args, expected", [
    (("--time-scaling", "fast"), "'fast'"),
    (("--time-scaling-margin", "0"), "(0, 1]"),
    (("--time-scaling-margin", "2"), "(0, 1]"),
])
def test_bad_values_are_one_line(args, expected):
    out = bringup("--config", CONFIG, "--no-record", *args, timeout=60)
    assert out.returncode == 2
    error = [line for line in out.stderr.splitlines() if "error:" in line]
    assert len(error) == 1 and expected in error[0] and "Traceback" not in out.stderr, \
        out.stderr
