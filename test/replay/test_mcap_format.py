"""Files written by `mcap_writer` follow rosbag2's MCAP storage: third-party readers open them."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.interfaces import QosDurability
from rosbags.typesys import Stores, get_typestore
from torque_control_runs.mcap_reader import McapRun
from torque_control_runs.mcap_writer import McapRunWriter
from torque_control_runs.msg_definitions import message_definition

FIXTURE = os.path.join(os.path.dirname(__file__), "..", "fixtures", "passivity_adaptive.mcap")


def definition_file(package: str, name: str) -> str:
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(":") + ["/opt/ros/jazzy"]
    paths = [Path(p) / "share" / package / "msg" / f"{name}.msg" for p in prefixes if p]
    return next(p for p in paths if p.is_file()).read_text()


def test_schema_is_the_full_definition_in_rosbag2_layout():
    text = message_definition("sensor_msgs/msg/JointState")
    own = definition_file("sensor_msgs", "JointState")
    assert text.startswith(own)
    sections = text.split("=" * 80 + "\n")
    assert [s.splitlines()[0] for s in sections[1:]] == ["MSG: std_msgs/Header",
                                                        "MSG: builtin_interfaces/Time"]
    event = message_definition("rcl_interfaces/msg/ParameterEvent")
    for dep in ("rcl_interfaces/Parameter", "rcl_interfaces/ParameterValue",
                "builtin_interfaces/Time"):
        assert event.count(f"\nMSG: {dep}\n") == 1


def test_rosbags_reads_topics_qos_and_messages():
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Rosbag2Reader(FIXTURE) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/joint_states"].msgtype == "sensor_msgs/msg/JointState"
        assert conns["/joint_states"].msgdef.format == MessageDefinitionFormat.MSG
        assert conns["/joint_states"].msgcount == 1500
        latched = conns["/controller/joint_trajectory"].ext.offered_qos_profiles[0]
        assert latched.durability == QosDurability.TRANSIENT_LOCAL
    with AnyReader([Path(FIXTURE)], default_typestore=typestore) as reader:
        states = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                  reader.messages([c for c in reader.connections if c.topic == "/joint_states"])]
    assert len(states) == 1500 and len(states[5].position) == 7
    stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states]
    assert np.all(np.diff(stamps) == 1_000_000)


def test_mcap_reader_decodes_every_message_and_finds_the_summary():
    with open(FIXTURE, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(McapRun(FIXTURE).counts().values())
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        decoded = sum(1 for _ in reader.iter_decoded_messages())
    assert decoded == summary.statistics.message_count
    with open(FIXTURE, "rb") as f:
        bag = {m.name: m.metadata for m in make_reader(f).iter_metadata()}["rosbag2"]
    info = yaml.safe_load(bag["serialized_metadata"])
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == decoded


def test_lz4_and_raw_cdr_round_trip(tmp_path):
    path = str(tmp_path / "lz4.mcap")
    with McapRunWriter(path, compression="lz4") as w:
        w.add_topic("/x", "std_msgs/msg/Float64MultiArray")
        for k in range(100):
            w.write("/x", {"layout": {"dim": [], "data_offset": 0}, "data": [k, 2.0 * k]}, k)
    run = McapRun(path)
    raw = McapRunWriter(str(tmp_path / "copy.mcap"))
    raw.add_topic("/x", run.types["/x"])
    for m in run.messages:
        raw.write_cdr("/x", m.data, m.log_time_ns)
    raw.close()
    copy = McapRun(str(tmp_path / "copy.mcap"))
    assert [list(m.decode().data) for m in copy.messages] == [[k, 2.0 * k] for k in range(100)]


def test_a_cut_file_still_yields_its_whole_chunks(tmp_path):
    data = Path(FIXTURE).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(0.6 * len(data))])
    run = McapRun(str(cut))
    full = McapRun(FIXTURE)
    assert run.truncated and not full.truncated
    assert 0 < len(run.messages) < len(full.messages)
    assert [m.data for m in run.messages] == [m.data for m in full.messages[:len(run.messages)]]
    with open(cut, "rb") as f:  # the mcap library's stream mode reads them too
        seen = 0
        try:
            for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                seen += 1
        except Exception:  # the cut record at the end
            pass
    assert seen >= len(run.messages)


def test_writing_replaying_and_reporting_need_no_rclpy(tmp_path):
    """The ROS-free harness records, and the offline tools read, without importing rclpy."""
    code = f"""
import sys
from torque_control_ros.cli import main
assert main(["sim", "--controller", "pd_gravity", "--duration", "0.2",
             "--record", {str(tmp_path / 'sim.mcap')!r}]) == 0
assert main(["replay", {str(tmp_path / 'sim.mcap')!r}]) == 0
assert main(["report", {str(tmp_path / 'sim.mcap')!r}, "--out", {str(tmp_path)!r}]) == 0
ros = sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "rosidl_runtime_py"))
assert not ros, ros
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
