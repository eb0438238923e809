"""What Foxglove needs from a recording, checked on a file (shared by the sim-record and the
bringup tests): /robot_description once (the URDF), /tf_static once and /tf whose transforms
are `LinkTransforms` at the recorded q, joint names in every Float64MultiArray layout,
metadata values without YAML markers, log times on the stamps' time base (docs/recordings.md),
every message decoded by mcap_ros2 and by rosbags' Jazzy type store."""

from __future__ import annotations


import numpy as np
import yaml
from numpy.testing import assert_allclose
from rosbags.typesys import Stores, get_typestore
from torque_control.kinematics import LinkTransforms
from torque_control.model import RobotModel
from torque_control_runs import array_layouts, robot_frames
from torque_control_runs.contract import NS, answered_state_ns, command_label, stamp_ns
from torque_control_runs.mcap_reader import McapRun

PER_STEP = ("/controller/commands", "/controller/tracking_error",
            "/controller/parameter_estimates")


def _pose(t) -> tuple[np.ndarray, np.ndarray]:
    tr, r = t.transform.translation, t.transform.rotation
    return np.array([tr.x, tr.y, tr.z]), np.array([r.x, r.y, r.z, r.w])


def _same_rotation(a, b) -> None:
    assert_allclose(abs(np.dot(a, b)), 1.0, atol=1e-12)  # q and -q are the same rotation


def check_recording(path: str, min_steps: int, exact: bool = True) -> dict:
    """Assert everything above on `path`; return counts per topic. `exact`: every message
    of a step logged at that step's stamp (a sim record; a recorder logs a controller output
    at the stamp of the latest state it took)."""
    run = McapRun(path)
    counts = run.counts()
    # /robot_description: once, the URDF text of the recorded robot
    (description,) = run.topic("/robot_description")
    urdf = description.decode().data
    source = run.metadata["torque_control.robot_description"]
    model = RobotModel.from_urdf(source["source"]) if not source["source"].startswith(
        "robot_description") else RobotModel(source["urdf"], "robot_description")
    # meshes by package:// URI: the same text on any machine and in any checkout
    assert urdf == robot_frames.description_urdf(model)
    assert "file://" not in urdf
    assert "<robot" in urdf
    for topic in ("/robot_description", "/tf_static"):
        assert yaml.safe_load(run.qos[topic])[0]["durability"] == "transient_local", topic
    links = LinkTransforms(model)
    # /tf_static: once, the fixed and locked joints
    (static,) = run.topic("/tf_static")
    transforms = static.decode().transforms
    assert [(t.header.frame_id, t.child_frame_id) for t in transforms] == \
        [(s.parent, s.child) for s in links.static]
    for t, s in zip(transforms, links.static):
        translation, rotation = _pose(t)
        assert_allclose(translation, s.translation, atol=1e-12)
        _same_rotation(rotation, s.rotation)
    # /tf: at the stamps of recorded states, LinkTransforms.moving(q) of that state
    states = {}
    for m in run.topic("/joint_states"):
        msg = m.decode()
        order = [list(msg.name).index(j) for j in model.joint_names]
        states[stamp_ns(msg.header.stamp)] = np.asarray(msg.position)[order]
    assert len(states) >= min_steps, len(states)
    tf_stamps = []
    for m in run.topic("/tf"):
        transforms = m.decode().transforms
        stamp = stamp_ns(transforms[0].header.stamp)
        tf_stamps.append(stamp)
        translations, rotations = links.moving(states[stamp])
        assert [(t.header.frame_id, t.child_frame_id) for t in transforms] == \
            list(zip(links.parents, links.children))
        for i, t in enumerate(transforms):
            translation, rotation = _pose(t)
            assert_allclose(translation, translations[i], atol=1e-12)
            _same_rotation(rotation, rotations[i])
    gaps = np.diff(tf_stamps)
    assert np.all(gaps >= robot_frames.TF_PERIOD_NS), gaps.min()
    span = max(states) - min(states)
    assert len(tf_stamps) >= span // robot_frames.TF_PERIOD_NS, (len(tf_stamps), span)
    # layouts name the joints
    names = list(model.joint_names)
    for topic in PER_STEP:
        for m in run.topic(topic)[:3] + run.topic(topic)[-3:]:
            layout = m.decode().layout
            got = array_layouts.labels(layout.dim)
            size = len(m.decode().data)
            blocks = {"/controller/commands": array_layouts.command_blocks(names),
                      "/controller/tracking_error": array_layouts.error_blocks(names),
                      "/controller/parameter_estimates": array_layouts.estimate_blocks(
                          names, size)}[topic]
            answered = answered_state_ns(layout)  # a live command's last dim names its state
            if topic == "/controller/commands" and answered is not None:
                blocks += ((command_label(answered), 1),)
            assert got == [label.split(",") for label, _ in blocks], (topic, got)
            assert [(d.size, d.stride) for d in layout.dim] == \
                [(s, st) for _, s, st in array_layouts.dims(blocks)]
    # metadata: plain text
    for name, record in run.metadata.items():
        if name.startswith("torque_control.parameters:"):
            for key, value in record.items():
                assert not value.endswith("...") and "\n..." not in value, (name, key, value)
    # log times: the stamps' time base (sim time from 0), a stamped message at its stamp
    assert run.metadata["torque_control.run"]["log_time"] == "stamps"
    last = max(states)
    for m in run.messages:
        assert 0 <= m.log_time_ns <= last + NS // 10, (m.topic, m.log_time_ns, last)
    for m in run.topic("/joint_states"):  # a state at its own stamp
        assert m.log_time_ns == stamp_ns(m.decode().header.stamp)
    taken = {0, *states}  # the recorder's clock: 0, then the latest state stamp it took
    for m in run.topic("/controller/reference"):
        # at its state's stamp (sim record), or at the latest state the recorder had taken
        # (how far behind depends on the recorder's backlog, not on the run)
        delay = m.log_time_ns - stamp_ns(m.decode().header.stamp)
        assert (delay == 0) if exact else m.log_time_ns in taken, delay
    for topic in run.types:
        log_times = [m.log_time_ns for m in run.topic(topic)]
        assert log_times == sorted(log_times), topic
    for m in run.topic("/tf"):  # derived or simulated: at its state's; live: as above
        delay = m.log_time_ns - stamp_ns(m.decode().transforms[0].header.stamp)
        assert (delay == 0) if exact else m.log_time_ns in taken, delay
    # every message decodes with rosbags' own Jazzy definitions too
    store = get_typestore(Stores.ROS2_JAZZY)
    for m in run.messages:
        store.deserialize_cdr(m.data, run.types[m.topic])
    return counts
