"""A ROS-free simulation (`harness.simulate`) written as the ROS nodes' recording would be:
same topics, same schemas, same run description (see `run_info`), the same Float64MultiArray
layouts (`array_layouts`), /robot_description, /tf_static and /tf as the recorder writes them
(`robot_frames`); log time = sim time (`contract`'s time convention).

So `torque-control replay` and `report` read a `sim --record` file and a `bringup` file alike.
"""

from __future__ import annotations

import numpy as np

from torque_control.laws import law_names, make_law

from . import array_layouts, robot_frames, run_info
from .contract import (COMMAND_TOPIC, CONTROLLER, ERROR_TOPIC, ESTIMATES_TOPIC, LATCHED_TOPICS,
                       OFFERED_QOS, RECORDED_TOPICS, REFERENCE_TOPIC, ROBOT_DESCRIPTION_TOPIC,
                       STATE_TOPIC, TF_STATIC_TOPIC, TF_TOPIC, TRAJECTORY_TOPIC, seconds_to_ns,
                       stamp_from_seconds)
from .mcap_writer import McapRunWriter

_STREAM = [dict(OFFERED_QOS)]
_LATCHED = [dict(OFFERED_QOS, depth=1, durability="transient_local")]
# topic: (type, offered QoS) of the streams a simulation has, as the nodes publish them
TOPICS = {topic: (RECORDED_TOPICS[topic], _LATCHED if topic in LATCHED_TOPICS else _STREAM)
          for topic in (STATE_TOPIC, COMMAND_TOPIC, REFERENCE_TOPIC, ERROR_TOPIC,
                        ESTIMATES_TOPIC, TRAJECTORY_TOPIC, ROBOT_DESCRIPTION_TOPIC,
                        TF_STATIC_TOPIC, TF_TOPIC)}


def controller_parameters(law, robot: str, torque_limits, torque_qp=None) -> dict:
    """The controller node's parameter values that reproduce `law` (and `torque_qp`): only
    names the node declares (its params-file check refuses others; the scenario is in the
    run record)."""
    values = {"controller_type": law.name, "robot": robot, "robot_description": "",
              "joints": list(law.model.joint_names),
              "torque_limits": np.asarray(torque_limits, dtype=float).tolist(),
              "torque_qp.enabled": torque_qp is not None}
    for name in law_names():
        gains = law.gains if name == law.name else make_law(name, law.model).gains
        values.update({f"{name}.{k}": list(v) if isinstance(v, tuple) else v
                       for k, v in gains.as_dict().items()})
    if law.friction is not None:
        values.update({"friction.viscous": law.friction.viscous.tolist(),
                       "friction.coulomb": law.friction.coulomb.tolist(),
                       "friction.smoothing": law.friction.smoothing})
    if torque_qp is not None:
        values["torque_qp.weighting"] = torque_qp.weighting
        values["torque_qp.solver"] = torque_qp.solver
    return values


def _header(t: float) -> dict:
    return {"stamp": stamp_from_seconds(t), "frame_id": ""}


def _array(values, layout: dict) -> dict:
    return {"layout": layout, "data": np.asarray(values, float).tolist()}


def trajectory_message(trajectory, joint_names) -> dict:
    """A SampledTrajectory as the JointTrajectory fields `cdr_encode` writes (stamp 0)."""
    points = [{"positions": q.tolist(), "velocities": v.tolist(), "accelerations": a.tolist(),
               "effort": [], "time_from_start": {"sec": s["sec"], "nanosec": s["nanosec"]}}
              for t, q, v, a, s in zip(trajectory.times, trajectory.positions,
                                       trajectory.velocities, trajectory.accelerations,
                                       (stamp_from_seconds(t) for t in trajectory.times))]
    return {"header": _header(0.0), "joint_names": list(joint_names), "points": points}


def record_simulation(path: str, result, law, trajectory, *, robot: str, scenario: str,
                      seed: int, torque_limits, torque_qp=None,
                      compression: str = "zstd") -> None:
    """Write `result` (a `SimResult` of `law` on `trajectory`, a `SampledTrajectory`)."""
    names = list(law.model.joint_names)
    with McapRunWriter(path, compression=compression) as w:
        w.add_metadata(run_info.VERSIONS, run_info.versions())
        w.add_metadata(run_info.RUN, {"recorded_by": run_info.SIM_RECORDED,
                                      "scenario": scenario, "seed": seed,
                                      "command_topic": COMMAND_TOPIC,
                                      "log_time": "stamps"})
        w.add_metadata(run_info.PARAMETERS + CONTROLLER, run_info.parameters_record(
            controller_parameters(law, robot, torque_limits, torque_qp), 0))
        w.add_metadata(run_info.ROBOT_DESCRIPTION,
                       run_info.robot_record(robot, law.model.urdf_xml))
        estimates = result.signals.get("pi_hat")  # only adaptive laws publish estimates
        for topic, (msg_type, qos) in TOPICS.items():
            if topic != ESTIMATES_TOPIC or estimates is not None:
                w.add_topic(topic, msg_type, qos)
        frames = robot_frames.RobotFrames(law.model)
        w.write(ROBOT_DESCRIPTION_TOPIC,
                robot_frames.string_message(robot_frames.description_urdf(law.model)), 0)
        w.write_cdr(TF_STATIC_TOPIC, frames.static_cdr(0), 0)
        w.write(TRAJECTORY_TOPIC, trajectory_message(trajectory, names), 0)
        command_layout = array_layouts.layout(array_layouts.command_blocks(names))
        error_layout = array_layouts.layout(array_layouts.error_blocks(names))
        estimate_layout = None if estimates is None else array_layouts.layout(
            array_layouts.estimate_blocks(names, np.shape(estimates)[1]))
        decimator = robot_frames.TfDecimator()
        previous_effort = np.zeros(len(names))
        for k, t in enumerate(result.t):
            ns = seconds_to_ns(t)
            w.write(STATE_TOPIC, {"header": _header(t), "name": names,
                                  "position": result.q[k].tolist(),
                                  "velocity": result.v[k].tolist(),
                                  "effort": previous_effort.tolist()}, ns)
            if decimator.due(ns):
                w.write_cdr(TF_TOPIC, frames.moving_cdr(ns, result.q[k]), ns)
            w.write(COMMAND_TOPIC, _array(result.tau_cmd[k], command_layout), ns)
            w.write(REFERENCE_TOPIC, {"header": _header(t), "name": names,
                                      "position": result.q_d[k].tolist(),
                                      "velocity": result.v_d[k].tolist(),
                                      "effort": result.a_d[k].tolist()}, ns)
            w.write(ERROR_TOPIC, _array(np.concatenate([result.q_d[k] - result.q[k],
                                                        result.v_d[k] - result.v[k]]),
                                        error_layout), ns)
            if estimates is not None:
                w.write(ESTIMATES_TOPIC, _array(estimates[k], estimate_layout), ns)
            previous_effort = result.tau_applied[k]
