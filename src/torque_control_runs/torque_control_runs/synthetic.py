"""A long recording written fast (ROS-free), for the memory figures of `make bench`: the
controller (`torque_control.controller.Controller`, as the node runs it) answers states that
follow the standard motion with a small deterministic offset, each step written as
`sim_record` writes a simulated one (state, command, reference, tracking error, estimates
of an adaptive law), one step at a time (memory flat in the length). No plant is simulated,
so it replays exactly; after the motion's end the trajectory holds its last point.

    python -m torque_control_runs.synthetic OUT.mcap SECONDS [LAW] [EVERY]

`EVERY` > 1 writes the auxiliary topics (reference, tracking error, estimates) only every
EVERY-th step (the controller's `state_publish_period`). `clock_jump=(k, seconds)` moves
every stamp from step k on by `seconds` (a plant restarted or paused): the states the
controller refuses while it takes the new clock are written without a command, as a node
records them.
"""

from __future__ import annotations

import sys

import numpy as np

from torque_control.controller import Controller
from torque_control.state_guard import StateRejected

from . import array_layouts, run_info
from .contract import (COMMAND_TOPIC, CONTROLLER, ERROR_TOPIC, ESTIMATES_TOPIC, STATE_TOPIC,
                       TRAJECTORY_TOPIC, command_label, split_ns)
from .mcap_writer import McapRunWriter
from .sim_record import TOPICS, controller_parameters, trajectory_message

MOTION = 10.0  # [s] of the standard motion; the rest holds its last point


def write(path: str, seconds: float, law_name: str = "pd_gravity", every: int = 1,
          dt: float = 1e-3, clock_jump: tuple[int, float] | None = None) -> int:
    """Write `seconds` of 1/dt Hz steps; returns the number of steps."""
    from torque_control_sim.experiment import prepare_run
    from torque_control_sim.scenarios import build_scenario

    scenario = build_scenario("nominal", "iiwa", 0)
    run = prepare_run(law_name, scenario, MOTION, dt=dt)
    run.close()
    model, law, trajectory = scenario.nominal, run.law, run.trajectory
    names = list(model.joint_names)
    parameters = dict(controller_parameters(law, "iiwa", scenario.torque_limits),
                      state_publish_period=every)
    controller = Controller(model, dict(parameters))
    controller.set_trajectory(trajectory, 0)
    steps = int(round(seconds / dt))
    with McapRunWriter(path) as w:
        w.add_metadata(run_info.VERSIONS, run_info.versions())
        w.add_metadata(run_info.RUN, {"recorded_by": run_info.SIM_RECORDED,
                                      "scenario": "synthetic", "seed": 0,
                                      "command_topic": COMMAND_TOPIC, "log_time": "stamps"})
        w.add_metadata(run_info.PARAMETERS + CONTROLLER,
                       run_info.parameters_record(parameters, 0))
        w.add_metadata(run_info.ROBOT_DESCRIPTION, run_info.robot_record("iiwa",
                                                                         model.urdf_xml))
        adaptive = controller.pi_hat is not None
        for topic in (STATE_TOPIC, COMMAND_TOPIC, "/controller/reference", ERROR_TOPIC,
                      TRAJECTORY_TOPIC) + ((ESTIMATES_TOPIC,) if adaptive else ()):
            w.add_topic(topic, *TOPICS[topic])
        w.write(TRAJECTORY_TOPIC, trajectory_message(trajectory, names), 0)
        command_layout = array_layouts.layout(array_layouts.command_blocks(names))
        command_layout["dim"].append({"label": "", "size": 1, "stride": 1})  # as the node's
        error_layout = array_layouts.layout(array_layouts.error_blocks(names))
        estimate_layout = array_layouts.layout(array_layouts.estimate_blocks(
            names, np.size(controller.pi_hat))) if adaptive else None
        offset = 0.01 * np.sin(np.arange(model.n))
        sequence = 0
        for k in range(steps):
            ns = (k + 1) * int(round(dt * 1e9))
            t = ns * 1e-9  # the motion goes on; only the stamps jump
            if clock_jump is not None and k >= clock_jump[0]:
                ns += int(round(clock_jump[1] * 1e9))
            q_d, v_d, _ = trajectory.sample(t)
            q, v = q_d + offset * np.cos(0.5 * t), v_d - 0.5 * offset * np.sin(0.5 * t)
            sec, nanosec = split_ns(ns)
            header = {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": ""}
            w.write(STATE_TOPIC, {"header": header, "name": names, "position": q,
                                  "velocity": v, "effort": np.zeros(model.n)}, ns)
            try:
                tau = controller.compute(ns, q, v)
            except StateRejected:  # a candidate of the new clock: no answer
                continue
            command_layout["dim"][-1]["label"] = command_label(ns)  # the state it answers
            w.write(COMMAND_TOPIC, {"layout": command_layout, "data": tau}, ns)
            if k % every:
                continue
            sequence += 1
            q_r, v_r, a_r = controller.reference
            w.write_cdr("/controller/reference", _encode_state(header, names, q_r, v_r, a_r),
                        ns, ns, sequence - 1)
            w.write(ERROR_TOPIC, {"layout": error_layout, "data": np.concatenate(
                [q_r - q, v_r - v])}, ns)
            if adaptive:
                w.write(ESTIMATES_TOPIC, {"layout": estimate_layout,
                                          "data": controller.pi_hat}, ns)
    return steps


def _encode_state(header, names, q, v, a) -> bytes:
    from .cdr_encode import joint_state

    return joint_state({"header": header, "name": names, "position": q, "velocity": v,
                        "effort": a})


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4, 5):
        print(__doc__.split("\n\n")[1].strip(), file=sys.stderr)
        sys.exit(2)
    write(sys.argv[1], float(sys.argv[2]), *(sys.argv[3:4] or ["pd_gravity"]),
          *(int(x) for x in sys.argv[4:5]))
