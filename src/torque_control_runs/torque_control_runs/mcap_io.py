"""MCAP files the way rosbag2's MCAP storage writes them, without rclpy.

Writer: `ros2` profile, `ros2msg` schemas (the full .msg text with its dependencies in the
`====` / `MSG: pkg/Type` format), `cdr` messages, the offered QoS of each topic in the channel
metadata (`offered_qos_profiles`, rosbag2 metadata version 9), a `rosbag2` metadata record
(`serialized_metadata`), chunked and compressed. Messages are written either as received CDR
bytes (the recorder node) or encoded here from plain objects (the ROS-free harness).

Reader: reads records in file order (the order they were received), which works for a
finalized file and for one whose writer was killed (only the written chunks are there).
"""

from __future__ import annotations

import os
import re
import struct
import time
from dataclasses import dataclass
from io import BytesIO
from types import SimpleNamespace
from functools import lru_cache
from typing import Any

import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

ROS_DISTRO = "jazzy"
ROSBAG2_VERSION = 9
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}
_DELIMITER = "=" * 80 + "\n"
_DURATION_INFINITE = {"sec": 9223372036, "nsec": 854775807}

# What rclpy's default publisher offers (reliable, volatile, keep last 10).
DEFAULT_QOS = {"history": "keep_last", "depth": 10, "reliability": "reliable",
               "durability": "volatile", "deadline": _DURATION_INFINITE,
               "lifespan": _DURATION_INFINITE, "liveliness": "automatic",
               "liveliness_lease_duration": _DURATION_INFINITE,
               "avoid_ros_namespace_conventions": False}


# --- message definitions --------------------------------------------------------------
def _share_dirs() -> list[str]:
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    return [os.path.join(p, "share") for p in prefixes if p] + ["/opt/ros/jazzy/share"]


def _normalize(type_name: str, package: str) -> str:
    """'Header' / 'std_msgs/Header' / 'std_msgs/msg/Header' -> 'std_msgs/msg/Header'."""
    parts = type_name.split("/")
    if len(parts) == 1:
        return "std_msgs/msg/Header" if type_name == "Header" else f"{package}/msg/{type_name}"
    return f"{parts[0]}/msg/{parts[-1]}"


@lru_cache(maxsize=None)
def _msg_file(msg_type: str) -> str:
    package, _, name = msg_type.split("/")
    for share in _share_dirs():
        path = os.path.join(share, package, "msg", name + ".msg")
        if os.path.isfile(path):
            with open(path, encoding="utf-8") as f:
                return f.read()
    raise FileNotFoundError(f"no definition of {msg_type} under AMENT_PREFIX_PATH "
                            f"(share/{package}/msg/{name}.msg)")


def _dependencies(msg_type: str) -> list[str]:
    package = msg_type.split("/")[0]
    deps = set()
    for line in _msg_file(msg_type).splitlines():
        fields = line.split("#", 1)[0].split()
        if len(fields) < 2:
            continue
        base = re.sub(r"(\[.*\]|<=\d+)$", "", fields[0])
        if base not in _PRIMITIVES:
            deps.add(_normalize(base, package))
    return sorted(deps)


@lru_cache(maxsize=None)
def message_definition(msg_type: str) -> str:
    """Full ros2msg text of `pkg/msg/Type` as rosbag2 stores it: the type's .msg file, then
    each dependency (depth first, once) after a `====` line and `MSG: pkg/Type`."""
    msg_type = _normalize(msg_type, "")
    seen = {msg_type}
    text = []

    def append(t: str) -> None:
        text.append(_msg_file(t))
        for dep in _dependencies(t):
            if dep not in seen:
                seen.add(dep)
                package, _, name = dep.split("/")
                text.append(f"\n{_DELIMITER}MSG: {package}/{name}\n")
                append(dep)

    append(msg_type)
    return "".join(text)


# --- QoS ------------------------------------------------------------------------------
def qos_yaml(profiles: list[dict]) -> str:
    """`offered_qos_profiles` as rosbag2 (metadata version 9) writes it in channel metadata."""
    return yaml.safe_dump([dict(DEFAULT_QOS, **p) for p in profiles], sort_keys=False,
                          default_flow_style=False).strip()


# --- time -----------------------------------------------------------------------------
def stamp_from_seconds(t: float) -> dict:
    """builtin_interfaces/Time of t [s] (rounded to the nanosecond)."""
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def seconds_from_stamp(stamp) -> float:
    """t [s] of a builtin_interfaces/Time, as rclpy's nodes compute it."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


# --- writing --------------------------------------------------------------------------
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
        self._writer = Writer(self._file, chunk_size=chunk_size,
                              compression=CompressionType[compression.upper()])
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
        msg_type = _normalize(msg_type, "")
        if msg_type not in self._schemas:
            self._schemas[msg_type] = self._writer.register_schema(
                msg_type, SchemaEncoding.ROS2, message_definition(msg_type).encode())
        qos = qos_yaml(qos_profiles if qos_profiles is not None else [{}])
        channel_id = self._writer.register_channel(
            topic, MessageEncoding.CDR, self._schemas[msg_type],
            {"offered_qos_profiles": qos, "topic_type_hash": type_hash})
        self.topics[topic] = _Topic(topic, msg_type, qos, type_hash, channel_id)

    def write_cdr(self, topic: str, data: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None) -> None:
        """Write a serialized (CDR) message unchanged."""
        info = self.topics[topic]
        self._writer.add_message(info.channel_id, log_time_ns, data,
                                 log_time_ns if publish_time_ns is None else publish_time_ns,
                                 sequence=info.count)
        info.count += 1
        if self._start_ns is None:
            self._start_ns = log_time_ns
        self._start_ns = min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)

    def write(self, topic: str, message: Any, log_time_ns: int) -> None:
        """Encode a message given as an object/dict with the message's field names."""
        info = self.topics[topic]
        if info.encoder is None:
            info.encoder = serialize_dynamic(info.type, message_definition(info.type))[info.type]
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


# --- reading --------------------------------------------------------------------------
@dataclass
class RecordedMessage:
    topic: str
    type: str
    log_time_ns: int
    data: bytes
    _decoder: Any

    def decode(self):
        return self._decoder(self.data)


class McapRun:
    """The content of a recorded run: metadata records and messages in file order.

    `truncated` is True when the file ends before its footer (a killed writer); what was
    written up to the last whole record is still read.
    """

    def __init__(self, path: str):
        self.path = path
        self.metadata: dict[str, dict[str, str]] = {}
        self.messages: list[RecordedMessage] = []
        self.types: dict[str, str] = {}
        self.qos: dict[str, str] = {}
        self.truncated = False
        self._read()

    def _read(self) -> None:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, Any] = {}
        # Per channel: (topic, type, decoder), set when its first message is read.
        by_channel: dict[int, tuple] = {}
        append = self.messages.append

        def on_record(record) -> None:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                by_channel.pop(record.id, None)
                self.types[record.topic] = schemas[record.schema_id].name
                self.qos[record.topic] = record.metadata.get("offered_qos_profiles", "")
            elif isinstance(record, Message):
                on_message(record.channel_id, record.log_time, record.data)
            elif isinstance(record, Metadata):
                self.metadata[record.name] = dict(record.metadata)

        def on_message(channel_id: int, log_time: int, data: bytes) -> None:
            known = by_channel.get(channel_id)
            if known is None:
                channel = channels[channel_id]
                if channel.schema_id not in decoders:
                    decoders[channel.schema_id] = _decoder(schemas[channel.schema_id])
                known = by_channel[channel_id] = (channel.topic, self.types[channel.topic],
                                                  decoders[channel.schema_id])
            append(RecordedMessage(known[0], known[1], log_time, data, known[2]))

        with open(self.path, "rb") as f:
            # Chunks come whole and are taken apart here (struct on the decompressed bytes:
            # the mcap reader's per-field stream reads were most of a replay's load time).
            records = StreamReader(f, validate_crcs=True, emit_chunks=True).records
            try:
                for record in records:
                    if isinstance(record, Chunk):
                        _read_chunk(record, on_record, on_message)
                    else:
                        on_record(record)
            except (McapError, EOFError, struct.error, ValueError) as exc:
                if not _is_truncation(exc):
                    raise
                self.truncated = True

    def topic(self, name: str) -> list[RecordedMessage]:
        return [m for m in self.messages if m.topic == name]

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {t: 0 for t in self.types}
        for m in self.messages:
            out[m.topic] += 1
        return out


def _is_truncation(exc: Exception) -> bool:
    return isinstance(exc, (EndOfFile, EOFError, struct.error)) or "truncat" in str(exc)


def _read_chunk(chunk: Chunk, on_record, on_message) -> None:
    """The records of a chunk in order, like mcap's `breakup_chunk` (same CRC check)."""
    stream, length = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(length)
    end, pos = len(data), 0
    unpack_head, unpack_message = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
    while pos < end:
        if pos + 9 > end:
            raise EndOfFile()
        opcode, length = unpack_head(data, pos)
        pos += 9
        stop = pos + length
        if stop > end:
            raise EndOfFile()
        if opcode == Opcode.MESSAGE:
            channel_id, _, log_time, _ = unpack_message(data, pos)
            on_message(channel_id, log_time, data[pos + 22:stop])
        elif opcode == Opcode.SCHEMA:
            on_record(Schema.read(ReadDataStream(BytesIO(data[pos:stop]))))
        elif opcode == Opcode.CHANNEL:
            on_record(Channel.read(ReadDataStream(BytesIO(data[pos:stop]))))
        pos = stop


_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")


def _decoder(schema: Schema):
    if schema.encoding != SchemaEncoding.ROS2:
        raise McapError(f"schema {schema.name}: encoding {schema.encoding!r}, expected ros2msg")
    generic = generate_dynamic(schema.name, schema.data.decode())[schema.name]
    fast = _FAST_DECODERS.get(_normalize(schema.name, ""))
    if fast is None or schema.data.decode() != message_definition_or_none(schema.name):
        return generic

    def decode(data: bytes):
        try:
            return fast(data)
        except (struct.error, IndexError, ValueError, UnicodeDecodeError):
            return generic(data)

    return decode


def message_definition_or_none(msg_type: str) -> str | None:
    try:
        return message_definition(msg_type)
    except FileNotFoundError:
        return None


# --- fast CDR decoding of the fixed-layout streams ------------------------------------
# Objects like mcap_ros2's dynamic decoder gives (SimpleNamespace, lists for arrays), for
# the per-step topics; any other layout, or bytes that do not parse whole, go the generic way.
class Time(SimpleNamespace):
    pass


class Header(SimpleNamespace):
    pass


class JointState(SimpleNamespace):
    pass


class MultiArrayDimension(SimpleNamespace):
    pass


class MultiArrayLayout(SimpleNamespace):
    pass


class Float64MultiArray(SimpleNamespace):
    pass


_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_LITTLE_ENDIAN_CDR = (b"\x00\x01", b"\x00\x03")


class _Cdr:
    __slots__ = ("data", "pos")

    def __init__(self, data: bytes):
        if data[:2] not in _LITTLE_ENDIAN_CDR:
            raise ValueError("not little-endian CDR")
        self.data, self.pos = data, 4

    def u32(self) -> int:
        self.pos += -(self.pos - 4) % 4
        (value,) = _U32.unpack_from(self.data, self.pos)
        self.pos += 4
        return value

    def string(self) -> str:
        n = self.u32()
        start = self.pos
        self.pos += n
        if n < 1 or self.pos > len(self.data) or self.data[self.pos - 1] != 0:
            raise ValueError("bad string")
        return self.data[start:self.pos - 1].decode()

    def doubles(self) -> list:
        n = self.u32()
        if n:
            self.pos += -(self.pos - 4) % 8
        start = self.pos
        self.pos += 8 * n
        if self.pos > len(self.data):
            raise ValueError("short array")
        return list(struct.unpack_from(f"<{n}d", self.data, start))

    def done(self) -> None:
        if len(self.data) - self.pos >= 4:  # CDR pads the end to 4 bytes, nothing more
            raise ValueError("bytes left")


def _header(cdr: _Cdr) -> Header:
    sec, nanosec = _STAMP.unpack_from(cdr.data, 4)
    cdr.pos = 12
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=cdr.string())


_names_seen: list = [b"", None]  # the last frame_id + name block: bytes, (frame_id, names)


def _joint_state(data: bytes) -> JointState:
    cdr = _Cdr(data)
    sec, nanosec = _STAMP.unpack_from(data, 4)
    block, known = _names_seen
    if known is not None and data.startswith(block, 12):  # the same joints as last time
        cdr.pos = 12 + len(block)
        frame_id, names = known[0], list(known[1])
    else:
        cdr.pos = 12
        frame_id = cdr.string()
        names = [cdr.string() for _ in range(cdr.u32())]
        _names_seen[:] = [data[12:cdr.pos], (frame_id, tuple(names))]
    header = Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)
    msg = JointState(header=header, name=names, position=cdr.doubles(),
                     velocity=cdr.doubles(), effort=cdr.doubles())
    cdr.done()
    return msg


def _float64_multi_array(data: bytes) -> Float64MultiArray:
    cdr = _Cdr(data)
    dims = []
    for _ in range(cdr.u32()):
        label = cdr.string()
        dims.append(MultiArrayDimension(label=label, size=cdr.u32(), stride=cdr.u32()))
    layout = MultiArrayLayout(dim=dims, data_offset=cdr.u32())
    msg = Float64MultiArray(layout=layout, data=cdr.doubles())
    cdr.done()
    return msg


_FAST_DECODERS = {"sensor_msgs/msg/JointState": _joint_state,
                  "std_msgs/msg/Float64MultiArray": _float64_multi_array}
