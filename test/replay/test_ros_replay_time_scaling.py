"""The trajectory node's `time_scaling` switched live none -> limits -> none on a lockstep run
(issue 24, item 4): each switch continues from the path point the controller reached, so the
reference q_d does not jump (no step of q_d across a switch larger than the largest step
elsewhere in the run), the controller follows each new trajectory from before its switch
point on, and the recording replays offline from the file alone to the replay tolerance."""

import re

import numpy as np
from numpy.testing import assert_allclose
from torque_control.model import RobotModel
from torque_control.trajectories import from_points, standard_sinusoid
from torque_control_runs import offline_replay
from torque_control_sim.scenarios import build_scenario

# `saturation`'s limits (joint 2's gravity at 0.92 of its limit: margin 0.95) give the
# standard motion a stretch 1.17, slowed to path speed 0.68-0.8 over path time 2.95-3.7 s
# (and after 4.5 s); the plant and the controller have the URDF's. The switches aim at
# there (the retiming takes a while of the run): full speed -> below 1, then back to 1.
LIMITS = build_scenario("saturation", "iiwa").torque_limits
CHANGES = ((2500, "time_scaling", "limits"), (3300, "time_scaling", "none"))
TOTAL, DURATION, LEAD = 4500, 5.0, 0.25
SWITCH = re.compile(r"(\w+) timing from path time ([\d.]+) s at state time ([\d.]+) s")
NS = 1_000_000_000


def _trajectories(steps, model):
    """(step index, start stamp [ns], SampledTrajectory) of every trajectory recorded."""
    out = []
    for k, step in enumerate(steps):
        for kind, msg, _ in step.events:
            if kind == "trajectory":
                (sec, nanosec), names, *fields = msg
                out.append((k, sec * NS + nanosec,
                            from_points(names, *fields, model.joint_names, model.limits)))
    return out


def test_a_live_time_scaling_switch_is_bumpless_and_replays(processes, tmp_path):
    path = str(tmp_path / "time_scaling.mcap")
    handshake = ["-p", "wait_for_recorder:=true"]
    plant = processes.start("plant", "--ros-args", "-p", "robot:=iiwa", "-p", "mode:=lockstep",
                            *handshake)
    controller = processes.start("controller", "--ros-args", "-p", "robot:=iiwa",
                                 "-p", "controller_type:=computed_torque", *handshake)
    trajectory = processes.start(
        "trajectory", "--ros-args", "-p", "robot:=iiwa", "-p", f"duration:={DURATION}",
        "-p", f"torque_limits:={LIMITS.tolist()}", "-p", "time_scaling.torque_margin:=0.95",
        "-p", f"time_scaling.switch_lead:={LEAD}", *handshake)
    recorder = processes.start("recorder", "--ros-args", "-p", f"output:={path}")
    changer = processes.start("change_parameters.py", "--node=trajectory",
                              *[str(x) for change in CHANGES for x in change], str(TOTAL))
    changer.communicate(timeout=180)
    assert changer.returncode == 0, processes.log("change_parameters.py")
    for proc in (plant, trajectory, controller, recorder):
        assert processes.stop(proc) == 0
    log = processes.log("trajectory")
    switches = [(name, float(s), round(float(t) * NS)) for name, s, t in SWITCH.findall(log)]
    assert [name for name, _, _ in switches] == ["limits", "none"], log

    recording = offline_replay.load(path)
    steps = recording.steps[:TOTAL]
    assert len(steps) == TOTAL
    model = RobotModel.from_urdf("iiwa")
    sent = _trajectories(steps, model)
    assert [start for _, start, _ in sent][0] == 0 and len(sent) == 3, sent
    stamps = np.array([s.stamp_ns for s in steps])
    q_d = np.array([s.reference[0] for s in steps])

    # After its switch point, each new trajectory is what the controller follows: it took it
    # before the old timing ended (within the head, where old and new agree).
    bounds = [start for _, start, _ in sent[2:]] + [stamps[-1] + 1]
    for (_, start, new), (_, _, at), until in zip(sent[1:], switches, bounds):
        after = (stamps >= at) & (stamps < until)
        assert after.sum() > 10
        expected = np.array([new.sample((t - start) * 1e-9)[0] for t in stamps[after]])
        assert_allclose(q_d[after], expected, rtol=0.0, atol=1e-9)
    # The switch changed the timing: limits lags the motion's own timing.
    motion = standard_sinusoid(model, DURATION)
    plain = np.array([motion.sample(t * 1e-9)[0] for t in stamps])
    assert np.max(np.abs(q_d - plain)) > 0.02

    # q_d continuous: no step across a switch (where q_d could jump: the steps around where
    # the trajectory came, and around its switch point) above the largest step elsewhere.
    steps_q = np.max(np.abs(np.diff(q_d, axis=0)), axis=1)
    across = np.zeros(steps_q.size, bool)
    for (came, _, _), (_, _, at) in zip(sent[1:], switches):
        switch_step = int(np.searchsorted(stamps, at))
        for k in (came, switch_step):
            across[max(k - 3, 0):k + 3] = True
    assert across.sum() == 4 * 6
    assert steps_q[across].max() <= steps_q[~across].max(), (
        f"q_d steps {steps_q[across].max():.3e} rad across a switch, at most "
        f"{steps_q[~across].max():.3e} elsewhere")

    result = offline_replay.replay(recording)
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE, (
        f"the run replays with {np.max(result.deviation):.3e} N m")
