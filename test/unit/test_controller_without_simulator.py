"""A controller for a real arm loads no simulator: the controller node and the offline replay
take their defaults (model, torque limits) from the robot description alone."""

import subprocess
import sys

import pytest

PROBE = """
import importlib, sys
importlib.import_module(sys.argv[1])
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("pybullet", "torque_control_sim"))
assert not loaded, loaded
assert "torque_control" in sys.modules  # the probe did import the module's dependencies
print("ok")
"""


@pytest.mark.parametrize("module", ["torque_control_ros.controller_node",
                                    "torque_control_runs.offline_replay"])
def test_module_loads_no_simulator(module):
    result = subprocess.run([sys.executable, "-c", PROBE, module], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip() == "ok"


def test_probe_sees_the_simulator():
    """The check can fail: the plant node does load PyBullet."""
    result = subprocess.run([sys.executable, "-c", PROBE, "torque_control_ros.plant_node"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode != 0 and "pybullet" in result.stderr
