"""Replay at the ROS level, over real DDS:
- a live bringup (lockstep plant, controller, trajectory, recorder, started at once) with a
  gain changed in the middle replays offline to 1e-9 from nothing but its file, the change
  placed where the controller stamped it; without its first steps it still replays;
- the `replay` executable drives a live controller through a golden fixture and finds the
  recorded torques (the replay regression test a CI runs)."""

import os
import subprocess

import numpy as np
import pytest
import yaml
from torque_control_runs import offline_replay, run_info
from torque_control_runs.mcap_reader import McapRun

from test_fixtures import _copy_with_parameters

FIXTURES = os.path.join(os.path.dirname(__file__), "..", "fixtures")
CHANGE_AT, TOTAL = 300, 900  # references before the gain change, and in all


def test_live_run_with_a_gain_change_replays_offline(processes, tmp_path):
    path = str(tmp_path / "live.mcap")
    common = ["-p", "robot:=iiwa", "-p", "scenario:=inertia_error"]
    # All at once, in any order: the start handshake is the nodes' (wait_for_recorder).
    handshake = ["-p", "wait_for_recorder:=true"]
    plant = processes.start("plant", "--ros-args", *common, "-p", "mode:=lockstep", *handshake)
    controller = processes.start("controller", "--ros-args", *common,
                                 "-p", "controller_type:=computed_torque", *handshake)
    trajectory = processes.start("trajectory", "--ros-args", "-p", "robot:=iiwa",
                                 "-p", "duration:=2.0", "-p", "sample_dt:=0.001", *handshake)
    recorder = processes.start("recorder", "--ros-args", "-p", f"output:={path}")
    changer = processes.start("change_parameters.py", str(CHANGE_AT), "computed_torque.kp",
                              "[300.0]", str(TOTAL))
    out, _ = changer.communicate(timeout=180)
    assert changer.returncode == 0, processes.log("change_parameters.py")
    for proc in (plant, trajectory, controller, recorder):
        assert processes.stop(proc) == 0

    run = McapRun(path)
    assert not run.truncated
    assert run_info.PARAMETERS + "controller" in run.metadata  # read at the start
    assert run_info.ROBOT_DESCRIPTION in run.metadata and run_info.VERSIONS in run.metadata
    changes = [m.decode() for m in run.topic("/parameter_events")
               if m.decode().node == "/controller" and m.decode().changed_parameters]
    assert [p.name for e in changes for p in e.changed_parameters] == ["computed_torque.kp"]

    recording = offline_replay.load(path)
    assert len(recording.steps) >= TOTAL
    stamps = np.array([s.stamp_ns for s in recording.steps])
    assert np.all(np.diff(stamps) == 1_000_000)  # every lockstep step, none lost
    result = offline_replay.replay(recording)
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE, (
        f"live run replays with {np.max(result.deviation):.3e} N m")
    assert stamps[0] == 0  # from the first step
    # The controller stamped the change with the state it first acted on: placed there.
    # (its first event, at the first step, holds every start value, whenever the recorder
    # read the parameters)
    start, *applied = [m.decode() for m in run.topic("/controller/applied_parameters")]
    assert start.stamp.sec == start.stamp.nanosec == 0
    assert "controller_type" in [p.name for p in start.changed_parameters]
    assert [p.name for e in applied for p in e.changed_parameters] == ["computed_torque.kp"]
    at = [k for k, s in enumerate(recording.steps) if any(e[0] == "applied" for e in s.events)]
    assert [recording.steps[k].stamp_ns for k in at] == [0, applied[0].stamp.nanosec +
                                                         applied[0].stamp.sec * 10**9]
    # Without the recorded change the replay does not match: the change was replayed.
    frozen = offline_replay.replay(recording, {"computed_torque.kp": 400.0})
    assert np.max(frozen.deviation) > 1e-3
    # A recording that misses the run's first steps (a recorder started late) still replays:
    # the trajectory's start is found from the recorded reference.
    late = str(tmp_path / "late.mcap")
    per_step = ("/joint_states", "/controller/commands", "/controller/reference",
                "/controller/tracking_error")
    _copy_with_parameters(path, late, {},
                          lambda k, m: not (m.topic in per_step and m.sequence <= 200))
    late_result = offline_replay.replay(offline_replay.load(late))
    assert [s.why for s in late_result.segments] == [
        "the first 200 steps are not recorded; the law keeps no state: exact after the gap"]
    assert np.max(late_result.deviation) <= offline_replay.DEFAULT_TOLERANCE


@pytest.mark.parametrize("law", ["passivity_adaptive", "robust_inverse_dynamics"])
def test_live_controller_reproduces_a_golden_fixture(processes, tmp_path, law):
    fixture = os.path.join(FIXTURES, f"{law}.mcap")
    params = tmp_path / "controller.yaml"
    printed = subprocess.run(["replay", "--controller-params", fixture], env=processes.env,
                             capture_output=True, text=True, timeout=60, check=True).stdout
    params.write_text(printed)
    assert yaml.safe_load(printed)["controller"]["ros__parameters"]["controller_type"] == law
    processes.start("controller", "--ros-args", "--params-file", str(params))
    output = str(tmp_path / "replayed.mcap")
    replay = processes.start("replay", fixture, "--ros-args", "-p", f"output:={output}")
    out, _ = replay.communicate(timeout=180)
    assert replay.returncode == 0, out + processes.log("replay")
    assert "replay: OK" in out
    steps = len(offline_replay.load(fixture).steps)
    counts = McapRun(output).counts()
    assert counts["/controller/commands"] == counts["/joint_states"] == steps
    again = offline_replay.replay(offline_replay.load(output))  # the live run's own file
    assert np.max(again.deviation) <= offline_replay.DEFAULT_TOLERANCE
