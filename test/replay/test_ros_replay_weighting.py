"""The torque QP's metric switched live through the controller node's parameter service
(`default` -> `identity` -> `default`, computed torque, whose default is mass_inverse) on a
lockstep run whose torque limits the law exceeds, recorded, then replayed offline from the
file alone to the replay tolerance (1e-9 N m), each change placed where the controller
stamped it."""

import numpy as np
import yaml
from torque_control.laws import law_class
from torque_control_runs import offline_replay
from torque_control_runs.mcap_reader import McapRun

# Below the standard motion's torque on joint 4 of the iiwa (3.8-8.5 N m from 0.25 to 1.5 s,
# gravity there up to 2.9): the QP is active in each stretch, the arm still held (RMS 0.03
# rad; tighter limits on joints 2 and 4 lost the arm within 2 s with either metric).
LIMITS = "[300.0, 300.0, 300.0, 3.5, 300.0, 300.0, 300.0]"
# (lyapunov is not switched to here: where the switch lands varies from run to run, and on
# some placements it pushed joint 7 past twice its velocity limit, the states were refused
# and the lockstep run stopped; docs/math.md section 7 has that hazard)
CHANGES = ((500, "torque_qp.weighting", "identity"),
           (1000, "torque_qp.weighting", "default"))
TOTAL = 1500


def test_a_live_metric_switch_replays_offline(processes, tmp_path):
    assert law_class("computed_torque").default_qp_weighting == "mass_inverse"
    path = str(tmp_path / "weighting.mcap")
    handshake = ["-p", "wait_for_recorder:=true"]
    plant = processes.start("plant", "--ros-args", "-p", "robot:=iiwa", "-p", "mode:=lockstep",
                            *handshake)
    controller = processes.start(
        "controller", "--ros-args", "-p", "robot:=iiwa", "-p", "controller_type:=computed_torque",
        "-p", f"torque_limits:={LIMITS}", "-p", "torque_qp.enabled:=true",
        "-p", "torque_qp.weighting:=default", *handshake)
    trajectory = processes.start("trajectory", "--ros-args", "-p", "robot:=iiwa",
                                 "-p", "duration:=2.0", "-p", "sample_dt:=0.001", *handshake)
    recorder = processes.start("recorder", "--ros-args", "-p", f"output:={path}")
    changer = processes.start("change_parameters.py",
                              *[str(x) for change in CHANGES for x in change], str(TOTAL))
    changer.communicate(timeout=300)
    assert changer.returncode == 0, processes.log("change_parameters.py")
    for proc in (plant, trajectory, controller, recorder):
        assert processes.stop(proc) == 0

    run = McapRun(path)
    applied = [(p.name, p.value.string_value) for m in run.topic("/controller/applied_parameters")
               for p in m.decode().changed_parameters if p.name == "torque_qp.weighting"]
    assert applied == [("torque_qp.weighting", "default"),  # the start values
                       ("torque_qp.weighting", "identity"),
                       ("torque_qp.weighting", "default")]
    recording = offline_replay.load(path)
    steps = recording.steps[:TOTAL]
    assert len(steps) == TOTAL
    at = [k for k, s in enumerate(steps) if any(e[0] == "applied" for e in s.events)]
    assert len(at) == 3 and at[0] == 0
    # Every metric had limits to work on: commands at a limit in each of the three stretches.
    limits = np.array(yaml.safe_load(LIMITS))
    at_limit = [any(np.any(np.abs(s.tau) >= limits - 1e-9) for s in steps[a:b]
                    if s.tau is not None) for a, b in zip(at, at[1:] + [TOTAL])]
    assert at_limit == [True, True, True]
    result = offline_replay.replay(recording)
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE, (
        f"the run replays with {np.max(result.deviation):.3e} N m")
    # Kept at its start value the replay departs: the switches were replayed.
    frozen = offline_replay.replay(recording, {"torque_qp.weighting": "default"})
    assert np.max(frozen.deviation) > 1e-6
