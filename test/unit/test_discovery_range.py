"""scripts/env.sh keeps a user's ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST only by default),
while the tests keep to this host whatever the shell says: a test session started with
SUBNET gives LOCALHOST to every child its helpers start."""

import os
import subprocess
import sys

import pytest
from process_helpers import NodeProcesses

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PROBE_OUT = "TORQUE_CONTROL_DISCOVERY_PROBE"  # set: the probe test below runs
VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"


def _sourced(range_value: str | None) -> str:
    env = {k: v for k, v in os.environ.items() if k != VARIABLE}
    if range_value is not None:
        env[VARIABLE] = range_value
    return subprocess.run(["bash", "-c", f"source scripts/env.sh && echo ${VARIABLE}"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=60,
                          check=True).stdout.split()[-1]


def test_env_sh_keeps_the_users_range_and_defaults_to_localhost():
    assert _sourced("SUBNET") == "SUBNET"
    assert _sourced(None) == "LOCALHOST"


@pytest.mark.skipif(PROBE_OUT not in os.environ, reason="run by the test below")
def test_probe_children_of_the_helpers(tmp_path):
    plain = subprocess.run([sys.executable, "-c", f"import os; print(os.environ['{VARIABLE}'])"],
                           capture_output=True, text=True, timeout=60, check=True).stdout
    nodes = NodeProcesses(str(tmp_path))
    child = nodes.start("/usr/bin/env")  # an absolute path: run as the node executables are
    assert child.wait(60) == 0
    node_env = dict(line.split("=", 1) for line in nodes.log(child).splitlines() if "=" in line)
    with open(os.environ[PROBE_OUT], "w") as f:
        f.write(f"{plain.strip()} {node_env[VARIABLE]}")


def test_children_of_the_test_helpers_see_localhost_when_the_shell_says_subnet(tmp_path):
    out = tmp_path / "seen"
    env = dict(os.environ, **{VARIABLE: "SUBNET", PROBE_OUT: str(out)})
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                             f"{__file__}::test_probe_children_of_the_helpers"],
                            cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert out.read_text() == "LOCALHOST LOCALHOST"
