"""MCAP files the way rosbag2's MCAP storage writes them, without rclpy: `ros2` profile,
`ros2msg` schemas (the full .msg text with its dependencies in the `====` / `MSG: pkg/Type`
format), `cdr` messages, the offered QoS of each topic in the channel metadata
(`offered_qos_profiles`, rosbag2 metadata version 9), a `rosbag2` metadata record
(`serialized_metadata`), chunked and compressed (`chunk_writer`). Messages are written
either as received CDR bytes (the recorder node) or encoded from plain objects (the ROS-free
harness, `cdr_encode`). The records are mcap's own (`mcap.records`, serialized by its
`RecordBuilder` in `chunk_writer`); mcap_ros2's decoder reads the files back.

Where the project keeps its own code instead of mcap_ros2's public `Writer`, and the figure
that needs it (docs/benchmarks_analysis.md, section 4):
- `chunk_writer`, the per-message path: mcap's `Writer` built a Message object per message,
  a third of the recorder's CPU a message (its main thread: 27 us a message before, 13 us
  after, with raw subscriptions); the budget is 20 us a message, which the bare DDS take
  alone already uses (20.4 us); the MCAP writing is now 0.95 us of it.
- `cdr_encode`: the nodes' per-step messages are CDR templates it encodes once
  (`cdr_templates`, 13-31 us less CPU a publish on the loop's critical path); off the hot
  path (`write`: sim --record, synthetic) it is byte for byte mcap_ros2's encoding at 16 us
  a JointState against 26 us through mcap_ros2's `Writer.write_message`.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

import yaml
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding

from . import cdr_encode
from .chunk_writer import ChunkWriter
from .contract import OFFERED_QOS
from .msg_definitions import message_definition, normalize_type

ROS_DISTRO = "jazzy"
ROSBAG2_VERSION = 9


def qos_yaml(profiles: list[dict]) -> str:
    """`offered_qos_profiles` as rosbag2 (metadata version 9) writes it in channel metadata."""
    return yaml.safe_dump([dict(OFFERED_QOS, **p) for p in profiles], sort_keys=False,
                          default_flow_style=False).strip()


class _Flushed:
    """File whose every write reaches the OS: the writer writes only whole chunks (and
    metadata), so a killed process leaves every finished chunk in the file."""

    def __init__(self, path: str):
        self._file = open(path, "wb")

    def write(self, data) -> int:
        n = self._file.write(data)
        self._file.flush()
        return n

    def tell(self) -> int:
        return self._file.tell()

    def close(self) -> None:
        self._file.close()


@dataclass
class _Topic:
    name: str
    type: str
    qos: str
    type_hash: str
    channel_id: int
    count: int = 0
    encoder: Any = None


class McapRunWriter:
    """Writes one rosbag2-compatible MCAP file; `close()` writes the summary and index."""

    def __init__(self, path: str, compression: str = "zstd", chunk_size: int = 256 * 1024):
        self.path = path
        self._file = _Flushed(path)
        self._writer = ChunkWriter(self._file, chunk_size=chunk_size,
                                   compression=compression.lower())
        self._writer.start(profile=Profile.ROS2, library="torque_control mcap_io (rosbag2 "
                                                         "mcap storage conventions)")
        self.compression = compression
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, _Topic] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self.metadata_names: set[str] = set()
        self._closed = False

    def add_topic(self, topic: str, msg_type: str, qos_profiles: list[dict] | None = None,
                  type_hash: str = "") -> None:
        """Declare a topic once before writing to it; qos_profiles: the publishers' offers."""
        if topic in self.topics:
            return
        msg_type = normalize_type(msg_type, "")
        if msg_type not in self._schemas:
            self._schemas[msg_type] = self._writer.register_schema(
                msg_type, SchemaEncoding.ROS2, message_definition(msg_type).encode())
        qos = qos_yaml(qos_profiles if qos_profiles is not None else [{}])
        channel_id = self._writer.register_channel(
            topic, MessageEncoding.CDR, self._schemas[msg_type],
            {"offered_qos_profiles": qos, "topic_type_hash": type_hash})
        self.topics[topic] = _Topic(topic, msg_type, qos, type_hash, channel_id)

    def write_cdr(self, topic: str, data: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None, sequence: int | None = None) -> None:
        """Write a serialized (CDR) message unchanged; `sequence`: its publisher's sequence
        number (default: the count of this topic's messages so far, from 0)."""
        info = self.topics[topic]
        self._writer.add_message(info.channel_id, log_time_ns, data,
                                 log_time_ns if publish_time_ns is None else publish_time_ns,
                                 info.count if sequence is None else sequence & 0xFFFFFFFF)
        info.count += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if log_time_ns > self._end_ns:
            self._end_ns = log_time_ns

    def write(self, topic: str, message: Any, log_time_ns: int) -> None:
        """Encode a message given as an object/dict with the message's field names."""
        info = self.topics[topic]
        if info.encoder is None:
            info.encoder = cdr_encode.encoder_for(info.type)
        self.write_cdr(topic, info.encoder(message), log_time_ns)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self.metadata_names.add(name)
        self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._writer.add_metadata("rosbag2", {"serialized_metadata": self._bag_metadata(),
                                              "ROS_DISTRO": ROS_DISTRO})
        self._writer.finish()
        self._file.close()

    def abandon(self) -> None:
        """Close the file as it is, without summary (the disk is full): the finished chunks
        stay readable, the reader reports the file as truncated."""
        self._closed = True
        try:
            self._file.close()
        except OSError:
            pass

    def _bag_metadata(self) -> str:
        """The BagMetadata YAML rosbag2 stores in the file (what `ros2 bag info` shows)."""
        start = self._start_ns if self._start_ns is not None else time.time_ns()
        duration = max(self._end_ns - start, 0)
        count = sum(t.count for t in self.topics.values())
        info = {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": yaml.safe_load(t.qos),
                                    "type_description_hash": t.type_hash},
                 "message_count": t.count} for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [os.path.basename(self.path)],
            "files": [{"path": os.path.basename(self.path),
                       "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": {},
            "ros_distro": ROS_DISTRO,
        }
        return yaml.safe_dump(info, sort_keys=False, default_flow_style=False)

    def __enter__(self) -> "McapRunWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
