"""Reads a recorded run (ROS-free): metadata records and messages in file order (the order
they were received), for a finalized file and for one whose writer was killed (only the
written chunks are there). Messages decode through mcap_ros2's public `DecoderFactory`, the
per-step streams through `cdr_decode` (checked against it field by field in the tests).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from io import BytesIO
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Metadata, MetadataIndex, Schema
from mcap.stream_reader import get_chunk_data_stream
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap_ros2.decoder import DecoderFactory

from .cdr_decode import FastDecoders
from .chunk_writer import MAGIC as MCAP_MAGIC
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
    installed: bool = False    # its schema is the installed definition (cdr_decode's arrays)

    def decode(self):
        return self._decoder(self.data)


class McapRun:
    """The content of a recorded run: metadata records and messages in file order.

    `truncated` is True when the file ends before its footer (a killed writer, a full disk);
    what was written up to the last whole record is still read. With `stream`, the messages
    are not held: `iter_messages()` reads them one chunk at a time (memory flat in the
    file's length), and the metadata comes from the summary (a finalized file) or from a
    first pass that decompresses nothing.
    """

    def __init__(self, path: str, stream: bool = False):
        self.path = path
        self.metadata: dict[str, dict[str, str]] = {}
        self.types: dict[str, str] = {}
        self.qos: dict[str, str] = {}
        self.truncated = False
        self._channel_counts: dict[int, list] = {}  # channel id -> [topic, messages read]
        if stream:
            self.messages = None
            self._scan_metadata()
        else:
            self.messages: list[RecordedMessage] = list(self.iter_messages())

    def _scan_metadata(self) -> None:
        with open(self.path, "rb") as f:
            if _summary_metadata(f, self.metadata):
                return
            f.seek(0)
            for opcode, body in _records(f, self, skip_chunks=True):
                if opcode == Opcode.METADATA:
                    record = Metadata.read(_stream(body))
                    self.metadata[record.name] = dict(record.metadata)

    def iter_messages(self):
        """Every message in file order, read as the file is (one chunk in memory)."""
        def route(topic, msg_type, installed, decoder):
            def message(sequence, log_time, publish_time, data):
                return (RecordedMessage(topic, msg_type, log_time, data, decoder, sequence,
                                        publish_time, installed),)
            return message
        return self.iter_routed(route)

    def iter_routed(self, route):
        """Every message in file order, one chunk in memory, given to its channel's handler:
        `route(topic, type, installed, decoder)` is asked once per channel for a
        `handler(sequence, log_time_ns, publish_time_ns, data)`, or None: that channel's
        messages are skipped unread (no bytes copied, no object built). What a handler
        returns (an iterable, empty for most messages) is yielded. `counts()` afterwards:
        the messages per topic, skipped ones too."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, Any] = {}
        generic, fast = DecoderFactory(), FastDecoders()  # this file's own, no global cache
        handlers: dict[int, Any] = {}  # per channel, asked for when its first message is read
        counts = self._channel_counts = {}

        def on_record(opcode: int, body) -> None:
            if opcode == Opcode.SCHEMA:
                record = Schema.read(_stream(body))
                schemas[record.id] = record
            elif opcode == Opcode.CHANNEL:
                record = Channel.read(_stream(body))
                channels[record.id] = record
                handlers.pop(record.id, None)
                self.types[record.topic] = schemas[record.schema_id].name
                self.qos[record.topic] = record.metadata.get("offered_qos_profiles", "")
            elif opcode == Opcode.METADATA:
                record = Metadata.read(_stream(body))
                self.metadata[record.name] = dict(record.metadata)

        def handler(channel_id: int):
            channel = channels[channel_id]
            if channel.schema_id not in decoders:
                decoders[channel.schema_id] = _decoder(schemas[channel.schema_id], generic,
                                                      fast)
            counts.setdefault(channel_id, [channel.topic, 0])
            decoder, installed = decoders[channel.schema_id]
            out = handlers[channel_id] = route(channel.topic, self.types[channel.topic],
                                               installed, decoder)
            return out

        with open(self.path, "rb") as f:
            for opcode, body in _records(f, self):
                if opcode == Opcode.CHUNK:
                    # Chunks are taken apart here (struct on the decompressed bytes: the
                    # mcap reader's per-field stream reads were most of a replay's load time)
                    try:
                        yield from _dispatch_chunk(body, on_record, handlers, handler, counts)
                    except EndOfFile:
                        self.truncated = True
                        return
                elif opcode == Opcode.MESSAGE:
                    channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(
                        body, 0)
                    take = handlers[channel_id] if channel_id in handlers else \
                        handler(channel_id)
                    counts[channel_id][1] += 1
                    out = take and take(sequence, log_time, publish_time, bytes(body[22:]))
                    if out:
                        yield from out
                else:
                    on_record(opcode, body)

    def counts_read(self) -> dict[str, int]:
        """Messages per topic of the last `iter_routed` pass (skipped ones too)."""
        out = {t: 0 for t in self.types}
        for topic, count in self._channel_counts.values():
            out[topic] = out.get(topic, 0) + count
        return out

    def topic(self, name: str) -> list[RecordedMessage]:
        return [m for m in self._messages() if m.topic == name]

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in self._messages():
            out[m.topic] = out.get(m.topic, 0) + 1
        return {**{t: 0 for t in self.types}, **out}

    def _messages(self):
        return self.messages if self.messages is not None else self.iter_messages()


_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_RECORD_AND_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # a message record's first 31 bytes
_UNKNOWN = object()  # a channel not asked about yet
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression len
_FOOTER = struct.Struct("<BQQQI")
# Data-section records the replays use; the others (message / chunk indexes, statistics,
# ...) are skipped unread.
_WANTED = frozenset({Opcode.CHUNK, Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL,
                     Opcode.METADATA})


def _stream(body) -> ReadDataStream:
    return ReadDataStream(BytesIO(body))


def _records(f, run: McapRun, skip_chunks: bool = False):
    """(opcode, body) of the data section's records in file order, up to the data end; a
    file cut short sets `run.truncated` and ends the iteration at the last whole record."""
    if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise McapError("not an MCAP file (no magic at its start)")
    read, unpack = f.read, _RECORD_HEAD.unpack
    while True:
        head = read(9)
        if len(head) < 9:
            run.truncated = True
            return
        opcode, length = unpack(head)
        if opcode == Opcode.DATA_END or opcode == Opcode.FOOTER:
            return
        if opcode not in _WANTED or (skip_chunks and opcode == Opcode.CHUNK):
            if f.seek(length, 1) > os.fstat(f.fileno()).st_size:
                run.truncated = True
                return
            continue
        body = read(length)
        if len(body) < length:
            run.truncated = True
            return
        yield opcode, body


def _summary_metadata(f, metadata: dict) -> bool:
    """The metadata records through the summary's metadata index (a finalized file: no pass
    over the data); False when the file has no usable summary."""
    size = os.fstat(f.fileno()).st_size
    tail = _FOOTER.size + len(MCAP_MAGIC)
    if size < len(MCAP_MAGIC) + tail:
        return False
    f.seek(size - tail)
    end = f.read(tail)
    if end[-len(MCAP_MAGIC):] != MCAP_MAGIC:
        return False
    opcode, length, summary_start, _, _ = _FOOTER.unpack_from(end, 0)
    if opcode != Opcode.FOOTER or length != 20 or not 0 < summary_start < size - tail:
        return False
    f.seek(summary_start)
    summary = f.read(size - tail - summary_start)
    pos, indexes = 0, []
    while pos + 9 <= len(summary):
        opcode, length = _RECORD_HEAD.unpack_from(summary, pos)
        if opcode == Opcode.METADATA_INDEX:
            indexes.append(MetadataIndex.read(_stream(summary[pos + 9:pos + 9 + length])))
        pos += 9 + length
    for index in indexes:
        f.seek(index.offset)
        record = f.read(index.length)
        opcode, length = _RECORD_HEAD.unpack_from(record, 0)
        if opcode != Opcode.METADATA:
            raise McapError(f"metadata index of {index.name!r} points to another record")
        entry = Metadata.read(_stream(record[9:]))
        metadata[entry.name] = dict(entry.metadata)
    return True


def _decompressed(body) -> bytes:
    """A chunk record's records, decompressed and checked against its CRC by mcap
    (`get_chunk_data_stream`, its CRCValidationError)."""
    start, end, size, crc, name_length = _CHUNK_HEAD.unpack_from(body, 0)
    at = _CHUNK_HEAD.size
    compression = bytes(body[at:at + name_length]).decode()
    at += name_length
    (length,) = struct.unpack_from("<Q", body, at)
    data = body[at + 8:at + 8 + length]
    if len(data) < length:
        raise EndOfFile()
    chunk = Chunk(compression=compression, data=data, message_start_time=start,
                  message_end_time=end, uncompressed_crc=crc, uncompressed_size=size)
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    out = stream.read(size)
    if len(out) != size:
        raise McapError(f"chunk: {len(out)} bytes decompressed, {size} announced")
    return out


def _dispatch_chunk(body, on_record, handlers: dict, handler, counts: dict):
    """The records of a chunk in order (the CRC checked as mcap's `breakup_chunk` does):
    each message given to its channel's handler (`handlers`, else `handler(channel id)`
    asks for it; None: skipped before its bytes are copied), what it returns yielded; the
    other records given to `on_record(opcode, body)`; a chunk whose records run past its
    end raises EndOfFile."""
    data = _decompressed(body)
    end, pos = len(data), 0
    unpack_head, unpack_both = _RECORD_HEAD.unpack_from, _RECORD_AND_MESSAGE_HEAD.unpack_from
    message, missing, both = Opcode.MESSAGE, handlers.get, _RECORD_AND_MESSAGE_HEAD.size
    while pos < end:
        if pos + both <= end:  # a message's heads read at once (the others' are ignored)
            opcode, length, channel_id, sequence, log_time, publish_time = unpack_both(data,
                                                                                       pos)
        elif pos + 9 <= end:
            opcode, length = unpack_head(data, pos)
            if opcode == message:  # too short for a message's head: cut
                raise EndOfFile()
        else:
            raise EndOfFile()
        start = pos + 9
        pos = start + length
        if pos > end:
            raise EndOfFile()
        if opcode == message:
            take = missing(channel_id, _UNKNOWN)
            if take is _UNKNOWN:
                take = handler(channel_id)
            counts[channel_id][1] += 1
            if take is not None:
                out = take(sequence, log_time, publish_time, data[start + 22:pos])
                if out:
                    yield from out
        else:
            on_record(opcode, data[start:pos])


def _decoder(schema: Schema, generic: DecoderFactory, fast: FastDecoders) -> tuple:
    """(decoder, installed): mcap_ros2's decoder; for a per-step stream whose schema is the
    installed definition (installed: True), the fast one, falling back to mcap_ros2's on
    bytes it does not parse whole."""
    if schema.encoding != SchemaEncoding.ROS2:
        raise McapError(f"schema {schema.name}: encoding {schema.encoding!r}, expected ros2msg")
    slow = generic.decoder_for(MessageEncoding.CDR, schema)
    quick = fast.decoder_for(schema.name)
    installed = schema.data.decode() == message_definition_or_none(schema.name)
    if quick is None or not installed:
        return slow, installed

    def decode(data: bytes):
        try:
            return quick(data)
        except (struct.error, IndexError, ValueError, UnicodeDecodeError):
            return slow(data)

    return decode, installed
