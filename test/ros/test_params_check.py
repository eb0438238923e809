"""A typo in a params file stops a run at its start with the closest valid name, and a node
that exits at start makes bringup stop at once with that node's reason (issue 10, item 7).
Real node processes from the install tree, real bringup."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import time

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "config", "sim.yaml")
STARTUP_TIMEOUT = 30.0  # bringup's wait for a node that never appears (before: the 30 s)


@pytest.fixture(scope="module")
def sim_config() -> dict:
    with open(CONFIG) as f:
        return yaml.safe_load(f)


def changed(config: dict, tmp_path, edit) -> str:
    config = copy.deepcopy(config)
    edit(config)
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return str(path)


def bringup(*args: str, timeout: float = 180.0):
    started = time.monotonic()
    result = subprocess.run([sys.executable, "-m", "torque_control_ros.cli", "bringup",
                             "--no-record", *args], capture_output=True, text=True, cwd=ROOT,
                            env=os.environ.copy(), timeout=timeout)
    return result, time.monotonic() - started


def last_line(text: str) -> str:
    return [x for x in text.splitlines() if x.strip()][-1]


def test_a_node_refuses_an_unknown_parameter_of_its_params_file(node_processes):
    proc = node_processes.start("controller", params={"robot": "iiwa",
                                                      "controler_type": "pd_gravity"})
    assert proc.wait(timeout=60) == 2
    log = node_processes.log(proc)
    assert "Traceback" not in log, log
    errors = [x for x in log.splitlines() if x.startswith("[ERROR]")]
    assert len(errors) == 1, log
    assert ("controller: unknown parameter 'controler_type' (did you mean "
            "'controller_type'?); allow_unknown_parameters:=true ignores them") in errors[0]


def test_allow_unknown_parameters_keeps_the_node_running(node_processes):
    proc = node_processes.start("controller", None, {"robot": "iiwa",
                                                     "controler_type": "pd_gravity",
                                                     "allow_unknown_parameters": True})
    warning = ("unknown parameter 'controler_type' (did you mean 'controller_type'?) "
               "(ignored: allow_unknown_parameters is true)")
    deadline = time.monotonic() + 60
    # both lines, whatever their order in the log (the warning is on stderr, the info on
    # stdout: a loaded machine showed the info first, the warning not yet there)
    while not ("waiting for a trajectory" in node_processes.log(proc)
               and warning in node_processes.log(proc)) and \
            time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    log = node_processes.log(proc)
    assert proc.poll() is None, log
    assert warning in log, log
    assert node_processes.stop(proc) == 0


def test_other_nodes_sections_and_wildcards_are_not_a_nodes_business(node_processes, tmp_path):
    """A node checks only the section under its own name: a shared file, with wildcard
    sections and the other nodes' parameters, starts it."""
    path = tmp_path / "shared.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"robot": "iiwa"}},
                                    "plant": {"ros__parameters": {"mode": "lockstep"}},
                                    "controller": {"ros__parameters": {
                                        "controller_type": "pd_gravity"}}}))
    proc = node_processes.start("controller", None, None, "--ros-args", "--params-file",
                                str(path))
    deadline = time.monotonic() + 60
    while "waiting for a trajectory" not in node_processes.log(proc) and \
            time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert proc.poll() is None, node_processes.log(proc)
    assert node_processes.stop(proc) == 0


def test_bringup_refuses_an_unknown_node_name(ros_domain, sim_config, tmp_path):
    config = changed(sim_config, tmp_path,
                     lambda c: c.update(controler=c.pop("controller")))
    result, seconds = bringup("--config", config, "--duration", "0.5")
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        f"torque-control bringup: error: params file {config}: unknown node 'controler' (did "
        "you mean 'controller'?); nodes: controller, plant, recorder, trajectory; "
        "--allow-unknown ignores it"], result.stderr
    assert "bringup: started" not in result.stdout  # before any node


def test_bringup_stops_at_once_on_a_parameter_typo_and_allow_unknown_goes_on(
        ros_domain, sim_config, tmp_path):
    config = changed(sim_config, tmp_path, lambda c: c["controller"]["ros__parameters"]
                     .update(controler_type="pd_gravity"))
    result, seconds = bringup("--config", config, "--duration", "0.5")
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    assert last_line(result.stderr).startswith(
        "torque-control bringup: error: controller exited at start with 2: [ERROR] params "
        f"file {config}: controller: unknown parameter 'controler_type' (did you mean "
        "'controller_type'?)"), result.stderr
    assert seconds < STARTUP_TIMEOUT, seconds
    result, _ = bringup("--config", config, "--duration", "0.5", "--allow-unknown")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "bringup: reached 0.5 s of sim time" in result.stdout
    assert "(ignored: allow_unknown_parameters is true)" in result.stderr


@pytest.mark.parametrize("node, name, value, reason", [
    ("controller", "blend_time", "fast", "Trying to set parameter 'blend_time' to 'fast' of "
                                         "type 'STRING', expecting type 'DOUBLE'"),
    ("plant", "dt", -1.0, "dt: must be >= 1e-05 and <= 0.1, got -1.0"),
    ("trajectory", "duration", "long", "Trying to set parameter 'duration' to 'long'"),
])
def test_a_node_that_exits_at_start_stops_bringup_at_once_with_its_reason(
        ros_domain, sim_config, tmp_path, node, name, value, reason):
    config = changed(sim_config, tmp_path,
                     lambda c: c[node]["ros__parameters"].update({name: value}))
    result, seconds = bringup("--config", config, "--duration", "2")
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    line = last_line(result.stderr)
    assert line.startswith(f"torque-control bringup: error: {node} exited at start with 2: "
                           "[ERROR] ") and reason in line, result.stderr
    assert seconds < STARTUP_TIMEOUT, seconds
    print(f"{node}.{name} = {value!r}: bringup exit 2 after {seconds:.1f} s")


def test_a_list_rcl_cannot_parse_is_refused_before_any_node(ros_domain, sim_config,
                                                              tmp_path):
    config = changed(sim_config, tmp_path, lambda c: c["controller"]["ros__parameters"]
                     .update(torque_limits=[100, 100.5, 100, 100, 100, 100, 100]))
    result, _ = bringup("--config", config, "--duration", "0.5")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"torque-control bringup: error: params file {config}: controller: torque_limits: a "
        "list must hold values of one type, got float, int (write 100.0, not 100, among "
        "doubles)"], result.stderr


def test_a_node_given_such_a_list_says_so_in_one_line(node_processes):
    proc = node_processes.start("controller", params={"torque_limits": [100, 100.5]})
    assert proc.wait(timeout=60) == 2
    log = node_processes.log(proc)
    assert "Traceback" not in log
    assert "[ERROR] failed to initialize rcl: Couldn't parse params file" in log, log


@pytest.mark.parametrize("make, expected", [
    (lambda d: str(d / "missing.mcap"), "no such file (expected an MCAP file)"),
    (lambda d: str(d), "is a directory, expected an MCAP file"),
    (lambda d: (d / "notes.txt").write_text("x") and str(d / "notes.txt"),
     "not an MCAP file (no MCAP magic at its start)"),
])
def test_the_replay_node_refuses_a_bad_file_in_one_line(ros_domain, tmp_path, make, expected):
    path = make(tmp_path)
    for args in ([path], ["--controller-params", path]):
        result = subprocess.run([os.path.join(ROOT, "install", "torque_control_ros", "lib",
                                              "torque_control_ros", "replay"), *args],
                                capture_output=True, text=True, timeout=60,
                                env=os.environ.copy())
        assert result.returncode == 2, result.stderr
        assert "Traceback" not in result.stderr
        assert [x for x in result.stderr.splitlines() if x.startswith("[ERROR]")] == [
            f"[ERROR] {path}: {expected}"], result.stderr
