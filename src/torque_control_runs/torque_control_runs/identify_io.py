"""What `torque-control identify` reads and writes (ROS-free; docs/identify.md).

Read: a recording's states (q, v) and the commands answering them, clipped to the recorded
`torque_limits` (the torque the actuators were given), split at lost steps into
contiguous segments, each filtered on its own (`identification.filtered_samples`).
Written: a node params file with a `controller: ros__parameters:` section (what the
controller declares today) and a `torque_control_identified:` block saying what each value is,
plus the URDF with the identified inertias (a payload: a fixed link of its own).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import yaml

from torque_control import urdf_edit
from torque_control.errors import TorqueControlError
from torque_control.identification import Fit, Samples, filtered_samples, inertia_matrix

from . import offline_replay, run_info
from .cli_args import load_checked
from .contract import STATE_TOPIC, stamp_ns
from .mcap_reader import McapRun

MIN_SEGMENT = 200  # steps: shorter contiguous pieces are left out (the filter's edges)
PAYLOAD_LINK = "identified_payload"
IDENTIFIED = "torque_control_identified"  # the section of what was identified


@dataclass
class RecordedRun:
    path: str
    model: object          # the recording's RobotModel (its /robot_description)
    segments: list         # Samples per contiguous piece
    steps: int
    truncated: bool


TORQUE_SOURCES = ("command", "effort")


def read_run(path: str, cutoff: float, every: int, torque: str = "command",
             pairing: str = "auto") -> RecordedRun:
    """The samples of one recording; `torque`: "command" (the commands, clipped to the
    recorded torque limits) or "effort" (the JointState effort field as the plant node
    fills it: the torque applied over the step before that state; a real arm's driver may
    report its measured torque there). `pairing` (`identification.PAIRINGS`, or "auto":
    "start" for this project's simulator, `sim --record` or a recorded /plant node, else
    "midpoint"). Raises TorqueControlError (one line, naming the file): not a readable MCAP
    run, no commands (or efforts) recorded, no contiguous piece long enough."""
    recording = load_checked(path, offline_replay.load)
    if pairing == "auto":
        pairing = "start" if simulated(path) else "midpoint"
    limits = offline_replay.torque_limits(recording.parameters, recording.model)
    period = recording.period_ns
    efforts = load_checked(path, _efforts, recording.model.joint_names) \
        if torque == "effort" else {}
    pieces, current, last_ns = [], [], None
    commands = 0

    for s in load_checked(path, lambda _: list(recording.iter_steps())):
        tau = s.tau if torque == "command" else efforts.get(s.stamp_ns + period)
        if tau is not None:
            commands += 1
        if s.q is None or s.v is None or tau is None:
            last_ns = None
            continue
        if last_ns is not None and s.stamp_ns - last_ns > 1.5 * period:
            pieces.append(current)
            current = []
        current.append((s.stamp_ns * 1e-9, s.q, s.v, np.clip(tau, -limits, limits)))
        last_ns = s.stamp_ns
    pieces.append(current)
    if not commands:
        what = "command" if torque == "command" else "JointState effort"
        raise TorqueControlError(f"{path}: no {what} recorded (nothing to fit torques to)")
    segments = []
    for piece in pieces:
        if len(piece) >= MIN_SEGMENT:
            t, q, v, tau = (np.array(x) for x in zip(*piece))
            segments.append(filtered_samples(t, q, v, tau, cutoff, every, pairing))
    if not segments:
        raise TorqueControlError(f"{path}: no {MIN_SEGMENT} contiguous steps with state and "
                                 f"command")
    return RecordedRun(path, recording.model, segments, sum(len(p) for p in pieces),
                       recording.truncated)


def simulated(path: str) -> bool:
    """The run is of this project's PyBullet plant: `sim --record`, or a /plant node's
    parameters recorded."""
    metadata = McapRun(path, stream=True).metadata
    return (metadata.get(run_info.RUN, {}).get("recorded_by") == run_info.SIM_RECORDED
            or run_info.PARAMETERS + "plant" in metadata)


def _efforts(path: str, joints) -> dict:
    """{state stamp [ns]: effort in `joints`' order} of the recorded /joint_states that
    carry an effort for every joint."""
    out = {}

    def route(topic, msg_type, installed, decoder):
        if topic != STATE_TOPIC:
            return None

        def handler(sequence, log_time, publish_time, data):
            msg = decoder(data)
            names = list(msg.name)
            if len(msg.effort) == len(names) and all(j in names for j in joints):
                out[stamp_ns(msg.header.stamp)] = np.array(
                    [msg.effort[names.index(j)] for j in joints], dtype=float)
            return ()
        return handler

    for _ in McapRun(path, stream=True).iter_routed(route):
        pass
    return out


def check_robot(run: RecordedRun, model) -> None:
    """The recording's arm must be `model`'s: the same controlled joints in the same order."""
    if tuple(run.model.joint_names) != tuple(model.joint_names):
        raise TorqueControlError(
            f"{run.path}: recorded robot ({', '.join(run.model.joint_names)}) does not match "
            f"--robot ({', '.join(model.joint_names)})")


def rms_per_joint(runs, model, predict) -> np.ndarray:
    """Torque-prediction RMS per joint [N m] over every segment of `runs`."""
    errors = [predict(model, s) - s.tau for r in runs for s in r.segments]
    return np.sqrt(np.mean(np.vstack(errors) ** 2, axis=0))


def payload_urdf(model, fit: Fit) -> str:
    """The model's URDF with the payload as a fixed link on the last joint's child link."""
    root = urdf_edit.parse(model.urdf_xml)
    parent = urdf_edit.child_link(root, model.joint_names[-1]).get("name")
    summary = fit.payload_summary()
    link = ET.SubElement(root, "link", name=PAYLOAD_LINK)
    urdf_edit.write_inertial(link, summary["mass"], summary["com"], summary["inertia"])
    joint = ET.SubElement(root, "joint", name=PAYLOAD_LINK + "_joint", type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=PAYLOAD_LINK)
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    return urdf_edit.to_string(root)


def links_urdf(model, fit: Fit) -> str:
    """The model's URDF with each body's identified inertia on its joint's child link; the
    links fixed to it (merged into the same body) lose theirs."""
    root = urdf_edit.parse(model.urdf_xml)
    moving = set(model.joint_names)
    children: dict = {}
    for joint in root.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(joint)
    for k, name in enumerate(model.joint_names):
        link = urdf_edit.child_link(root, name)
        body = fit.pi[10 * k:10 * k + 10]
        m = float(body[0])
        c = body[1:4] / m
        inertia = inertia_matrix(body) - m * (c @ c * np.eye(3) - np.outer(c, c))
        urdf_edit.write_inertial(link, m, c, inertia)
        stack = list(children.get(link.get("name"), []))
        while stack:  # links rigidly attached (fixed or locked joints): merged above
            joint = stack.pop()
            if joint.get("name") in moving:
                continue
            child = root.find(f"link[@name='{joint.find('child').get('link')}']")
            if child is not None and child.find("inertial") is not None:
                child.remove(child.find("inertial"))
            if child is not None:
                stack += children.get(child.get("name"), [])
    return urdf_edit.to_string(root)


def params_document(model, fit: Fit, *, recordings, holdout, urdf_path, filter_text,
                    rms: dict) -> dict:
    """The YAML document: `controller: ros__parameters:` with what the controller declares
    (the payload as `uncertainty.payload_*`, friction as `friction.*`), and
    `torque_control_identified:` with every identified value and what it is."""
    controller = {}
    payload = fit.payload_summary()
    if payload is not None:
        controller["uncertainty.payload_mass"] = [0.95 * payload["mass"], 1.05 * payload["mass"]]
        controller["uncertainty.payload_com"] = [float(x) for x in payload["com"]]
    if "friction" in fit.modes:
        for name, value in (("friction.viscous", fit.viscous), ("friction.coulomb", fit.coulomb),
                            ("friction.smoothing", fit.smoothing)):
            controller[name] = np.asarray(value).tolist()
    identified = {
        "what": "identified by torque-control identify from recorded motion (docs/identify.md)",
        "robot_joints": list(model.joint_names),
        "identified": list(fit.modes),
        "recordings": list(recordings),
        "filter": filter_text,
        "urdf": urdf_path or "",
        "base_parameters": int(fit.base_rank),
        "condition_number": float(fit.condition),
        "torque_rms": {k: [float(x) for x in v] for k, v in rms.items()},
        "torque_rms_note": "[N m] per joint, prediction vs recorded (filtered) torque: "
                           "nominal = the URDF without friction, identified = this fit",
    }
    if holdout:  # (rcl's params parser refuses an empty list)
        identified["holdout"] = list(holdout)
    if payload is not None:
        i = payload["inertia"]
        identified["payload"] = {
            "note": "a rigid body fixed to the last joint's child link "
                    f"({model.joint_names[-1]}'s frame): mass [kg], centre of mass [m] and "
                    "inertia about it [kg m^2] (ixx, ixy, ixz, iyy, iyz, izz) in that frame",
            "mass": payload["mass"], "com": [float(x) for x in payload["com"]],
            "inertia": [float(x) for x in (i[0, 0], i[0, 1], i[0, 2], i[1, 1], i[1, 2],
                                           i[2, 2])]}
    if "friction" in fit.modes:
        identified["friction"] = {
            "note": "tau_f = b v + f_c tanh(v / v_s) per joint, the torque spent on friction: "
                    "viscous b [N m s/rad], coulomb f_c [N m], smoothing v_s [rad/s]",
            "viscous": fit.viscous.tolist(), "coulomb": fit.coulomb.tolist(),
            "smoothing": fit.smoothing}
    # both sections are node sections, so the file is a params file rcl and `sim
    # --params-file` read (no node is named torque_control_identified)
    return {"controller": {"ros__parameters": controller},
            IDENTIFIED: {"ros__parameters": identified}}


def write_yaml(path: str, document: dict) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write("# torque-control identify: the controller's section holds what it declares "
                "today;\n# torque_control_identified (no node has that name) says what was "
                "identified and how.\n")
        yaml.safe_dump(document, f, sort_keys=False, default_flow_style=None, width=100)


def all_samples(runs) -> list[Samples]:
    return [s for r in runs for s in r.segments]
