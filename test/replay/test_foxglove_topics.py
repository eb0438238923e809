"""Foxglove's view of `sim --record` files (test/foxglove_checks.py): /robot_description,
/tf_static and /tf matching LinkTransforms at the recorded q, joint-named layouts, plain
metadata, sim-time log times; the recorder's /tf derivation gives the same bytes."""

import os
import subprocess
import sys

import pytest
from torque_control_runs.derived_tf import DerivedTf
from torque_control_runs.mcap_reader import McapRun
from torque_control_runs.mcap_writer import McapRunWriter
from torque_control_runs.run_info import plain_text, read_parameters

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from foxglove_checks import check_recording  # noqa: E402

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures")


def sim_record(path, robot: str, law: str = "passivity_adaptive", duration: str = "0.5"):
    subprocess.run([sys.executable, "-m", "torque_control_runs.cli", "sim", "--robot", robot,
                    "--controller", law, "--duration", duration, "--record", str(path)],
                   check=True, stdout=subprocess.DEVNULL)


@pytest.mark.parametrize("robot", ["iiwa", "panda"])
def test_sim_record_carries_what_foxglove_draws(tmp_path, robot):
    path = tmp_path / f"{robot}.mcap"
    sim_record(path, robot)
    counts = check_recording(str(path), min_steps=500)
    assert counts["/robot_description"] == counts["/tf_static"] == 1
    assert counts["/tf"] == 25  # 0.5 s at 50 Hz of sim time
    if robot == "panda":  # hand and locked fingers: static transforms exist
        assert len(McapRun(str(path)).topic("/tf_static")[0].decode().transforms) == 5


@pytest.mark.parametrize("name", sorted(f for f in os.listdir(FIXTURES) if f.endswith(".mcap")))
def test_fixtures_carry_what_foxglove_draws(name):
    check_recording(os.path.join(FIXTURES, name), min_steps=1500)


def test_derived_tf_is_the_sim_records_tf(tmp_path):
    """What the recorder writes without tf2_msgs, from /robot_description and /joint_states,
    is byte for byte what `sim --record` writes."""
    source = tmp_path / "sim.mcap"
    sim_record(source, "panda", "computed_torque")
    derived_path = tmp_path / "derived.mcap"
    with McapRunWriter(str(derived_path)) as writer:
        derived = DerivedTf(writer)
        for m in McapRun(str(source)).messages:
            if m.topic == "/robot_description":
                derived.on_description(m.data, m.log_time_ns)
            elif m.topic == "/joint_states":
                derived.on_state(m.data, m.log_time_ns)
    for topic in ("/tf_static", "/tf"):
        want = [(m.data, m.log_time_ns) for m in McapRun(str(source)).topic(topic)]
        got = [(m.data, m.log_time_ns) for m in McapRun(str(derived_path)).topic(topic)]
        assert got == want and want, topic


def test_derived_tf_gives_up_in_one_line_on_a_bad_description(tmp_path, capsys):
    with McapRunWriter(str(tmp_path / "x.mcap")) as writer:
        derived = DerivedTf(writer)
        derived.on_description(b"\x00\x01\x00\x00\x06\x00\x00\x00<robo\x00", 0)
        derived.on_state(b"\x00\x01\x00\x00" + bytes(8), 0)
        assert "/tf" not in writer.topics
    err = capsys.readouterr().err.strip()
    assert err.startswith("recorder: no /tf derived: cannot build the model") and \
        "\n" not in err


@pytest.mark.parametrize("value", [100.0, 3, True, None, "computed_torque", "", "1.0",
                                   [1.0, 2.0], ["a", "b"], "<robot name='x'>\n</robot>"])
def test_parameter_values_are_plain_text_that_reads_back(value):
    text = plain_text(value)
    assert "\n..." not in text and not text.endswith("...")
    assert read_parameters({"p": text, "_stamp_ns": "0", "_events_before": "2"}) == \
        ({"p": value}, 0)


@pytest.mark.parametrize("robot", ["iiwa", "panda"])
def test_own_tf_encoding_is_the_generic_encoders_byte_for_byte(robot):
    import numpy as np
    from mcap_ros2._dynamic import serialize_dynamic
    from torque_control.model import RobotModel
    from torque_control_runs.msg_definitions import message_definition
    from torque_control_runs.robot_frames import RobotFrames

    tf = "tf2_msgs/msg/TFMessage"
    encode = serialize_dynamic(tf, message_definition(tf))[tf]
    model = RobotModel.from_urdf(robot)
    frames = RobotFrames(model)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(model.limits.lower, model.limits.upper)
        stamp = int(rng.integers(0, 2**40))
        assert frames.moving_cdr(stamp, q) == encode(frames.moving_message(stamp, q))
    assert frames.static_cdr(12345) == encode(frames.static_message(12345))


def test_layout_strides_are_multiarray_strides():
    from torque_control_runs import array_layouts

    joints = ["a", "b", "c"]
    assert array_layouts.dims(array_layouts.error_blocks(joints)) == [("e,ed", 2, 6),
                                                                        ("a,b,c", 3, 3)]
    assert array_layouts.dims(array_layouts.estimate_blocks(joints, 30))[0] == ("a,b,c", 3, 30)
    assert array_layouts.estimate_blocks(joints, 4) == (("pi_hat", 4),)
