"""Reads a recorded run (ROS-free): metadata records and messages in file order (the order
they were received), for a finalized file and for one whose writer was killed (only the
written chunks are there). Messages decode through mcap_ros2's public `DecoderFactory`, the
per-step streams through `cdr_decode` (checked against it field by field in the tests).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from io import BytesIO
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap_ros2.decoder import DecoderFactory

from .cdr_decode import FastDecoders
from .msg_definitions import message_definition_or_none


@dataclass
class RecordedMessage:
    topic: str
    type: str
    log_time_ns: int
    data: bytes
    _decoder: Any
    sequence: int = 0          # the publisher's sequence number (recorder) or the count
    publish_time_ns: int = 0   # the publisher's source time (recorder) or the log time

    def decode(self):
        return self._decoder(self.data)


class McapRun:
    """The content of a recorded run: metadata records and messages in file order.

    `truncated` is True when the file ends before its footer (a killed writer, a full disk);
    what was written up to the last whole record is still read. With `stream`, the messages
    are not held: `iter_messages()` reads them one chunk at a time (memory flat in the
    file's length), and the metadata comes from a first pass that decompresses nothing.
    """

    def __init__(self, path: str, stream: bool = False):
        self.path = path
        self.metadata: dict[str, dict[str, str]] = {}
        self.types: dict[str, str] = {}
        self.qos: dict[str, str] = {}
        self.truncated = False
        if stream:
            self.messages = None
            self._scan_metadata()
        else:
            self.messages: list[RecordedMessage] = list(self.iter_messages())

    def _records(self, f):
        """Top-level records; a cut at the end sets `truncated` and ends the iteration."""
        records = StreamReader(f, validate_crcs=True, emit_chunks=True).records
        try:
            yield from records
        except (McapError, EOFError, struct.error, ValueError) as exc:
            if not _is_truncation(exc):
                raise
            self.truncated = True

    def _scan_metadata(self) -> None:
        with open(self.path, "rb") as f:
            for record in self._records(f):
                if isinstance(record, Metadata):
                    self.metadata[record.name] = dict(record.metadata)

    def iter_messages(self):
        """Every message in file order, read as the file is (one chunk in memory)."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, Any] = {}
        generic, fast = DecoderFactory(), FastDecoders()  # this file's own, no global cache
        # Per channel: (topic, type, decoder), set when its first message is read.
        by_channel: dict[int, tuple] = {}

        def on_record(record) -> None:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                by_channel.pop(record.id, None)
                self.types[record.topic] = schemas[record.schema_id].name
                self.qos[record.topic] = record.metadata.get("offered_qos_profiles", "")
            elif isinstance(record, Metadata):
                self.metadata[record.name] = dict(record.metadata)

        def message(channel_id: int, log_time: int, data: bytes, sequence: int,
                    publish_time: int) -> RecordedMessage:
            known = by_channel.get(channel_id)
            if known is None:
                channel = channels[channel_id]
                if channel.schema_id not in decoders:
                    decoders[channel.schema_id] = _decoder(schemas[channel.schema_id],
                                                          generic, fast)
                known = by_channel[channel_id] = (channel.topic, self.types[channel.topic],
                                                  decoders[channel.schema_id])
            return RecordedMessage(known[0], known[1], log_time, data, known[2], sequence,
                                   publish_time)

        with open(self.path, "rb") as f:
            # Chunks come whole and are taken apart here (struct on the decompressed bytes:
            # the mcap reader's per-field stream reads were most of a replay's load time).
            for record in self._records(f):
                if isinstance(record, Chunk):
                    try:
                        for item in _read_chunk(record, on_record):
                            yield message(*item)
                    except (McapError, EOFError, struct.error, ValueError) as exc:
                        if not _is_truncation(exc):
                            raise
                        self.truncated = True
                        return
                elif isinstance(record, Message):
                    yield message(record.channel_id, record.log_time, record.data,
                                  record.sequence, record.publish_time)
                else:
                    on_record(record)

    def topic(self, name: str) -> list[RecordedMessage]:
        return [m for m in self._messages() if m.topic == name]

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in self._messages():
            out[m.topic] = out.get(m.topic, 0) + 1
        return {**{t: 0 for t in self.types}, **out}

    def _messages(self):
        return self.messages if self.messages is not None else self.iter_messages()


def _is_truncation(exc: Exception) -> bool:
    return isinstance(exc, (EndOfFile, EOFError, struct.error)) or "truncat" in str(exc)


def _read_chunk(chunk: Chunk, on_record):
    """The records of a chunk in order, like mcap's `breakup_chunk` (same CRC check):
    messages yielded as (channel, log time, data, sequence, publish time), the others given
    to `on_record`."""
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
            channel_id, sequence, log_time, publish_time = unpack_message(data, pos)
            yield channel_id, log_time, data[pos + 22:stop], sequence, publish_time
        elif opcode == Opcode.SCHEMA:
            on_record(Schema.read(ReadDataStream(BytesIO(data[pos:stop]))))
        elif opcode == Opcode.CHANNEL:
            on_record(Channel.read(ReadDataStream(BytesIO(data[pos:stop]))))
        pos = stop


_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")


def _decoder(schema: Schema, generic: DecoderFactory, fast: FastDecoders):
    """mcap_ros2's decoder; for a per-step stream whose schema is the installed definition,
    the fast one, falling back to mcap_ros2's on bytes it does not parse whole."""
    if schema.encoding != SchemaEncoding.ROS2:
        raise McapError(f"schema {schema.name}: encoding {schema.encoding!r}, expected ros2msg")
    slow = generic.decoder_for(MessageEncoding.CDR, schema)
    quick = fast.decoder_for(schema.name)
    if quick is None or schema.data.decode() != message_definition_or_none(schema.name):
        return slow

    def decode(data: bytes):
        try:
            return quick(data)
        except (struct.error, IndexError, ValueError, UnicodeDecodeError):
            return slow(data)

    return decode
