"""The MCAP writer of a recording (ROS-free): the records mcap's `Writer` writes (header,
chunks with their message indexes, metadata, the summary: schemas, channels, statistics,
chunk / metadata indexes, summary offsets, footer), with the per-message path in a
bytearray: a message is one struct pack and two appends (mcap's Writer builds a Message
object and writes its fields one by one: a third of the recorder's time per message).

Each chunk is written, with its message indexes, in one `write` once it is full, so a
killed process leaves every finished chunk readable.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")        # opcode, length, channel, sequence, log, publish
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_CHUNK_HEAD = struct.Struct("<BQQQQI")      # opcode, length, start, end, size, crc
_RECORD = struct.Struct("<BQ")


def _compressor(compression: str):
    """The compressor mcap's Writer uses (its optional dependencies, as it imports them)."""
    from mcap import writer as mcap_writer

    if compression == "zstd" and mcap_writer.zstandard is not None:
        return mcap_writer.zstandard.ZstdCompressor().compress
    if compression == "lz4" and mcap_writer.lz4 is not None:
        return mcap_writer.lz4.frame.compress
    if compression == "":
        return bytes
    raise ValueError(f"compression: unknown {compression!r}; use zstd, lz4 or none")


class ChunkWriter:
    """MCAP writer: `start`, `register_schema` / `register_channel`, `add_message`,
    `add_metadata`, `finish` (as mcap's Writer, chunked, every index)."""

    def __init__(self, stream, chunk_size: int = 256 * 1024, compression: str = "zstd"):
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = "" if compression == "none" else compression
        self._compress = _compressor(self._compression)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._metadata_count = 0
        self._message_count = 0
        self._start = self._end = None  # log times over the file
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._buffer = bytearray()
        self._index: dict[int, list] = {}  # channel -> [log time, offset, ...]
        self._chunk_start = self._chunk_end = None

    # --- records ----------------------------------------------------------------------
    def start(self, profile: str, library: str) -> None:
        builder = RecordBuilder()
        Header(profile, library).write(builder)
        self._stream.write(MAGIC + bytes(builder.end()))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._in_chunk(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=metadata)
        self._channels.append(channel)
        self._in_chunk(channel)
        return channel.id

    def _in_chunk(self, record) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self._buffer += builder.end()

    def add_message(self, channel_id: int, log_time: int, data, publish_time: int,
                    sequence: int) -> None:
        buffer = self._buffer
        offset = len(buffer)
        buffer += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id,
                                sequence, log_time, publish_time)
        buffer += data
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time, offset)
        if self._chunk_start is None:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        if len(buffer) > self._chunk_size:
            self.flush_chunk()

    def flush_chunk(self) -> None:
        """Write the chunk in progress (if it has a message) and its message indexes."""
        if not self._index:
            return
        data = bytes(self._buffer)
        compressed = self._compress(data)
        name = self._compression.encode()
        offset = self._stream.tell()
        body = bytearray(_CHUNK_HEAD.pack(Opcode.CHUNK, 8 * 3 + 4 + 4 + len(name) + 8
                                          + len(compressed), self._chunk_start,
                                          self._chunk_end, len(data), zlib.crc32(data)))
        body += struct.pack("<I", len(name)) + name + struct.pack("<Q", len(compressed))
        body += compressed
        chunk_length = len(body)
        index_offsets = {}
        for channel_id, entries in self._index.items():
            index_offsets[channel_id] = offset + len(body)
            body += _RECORD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + 8 * len(entries))
            body += struct.pack(f"<HI{len(entries)}Q", channel_id, 8 * len(entries), *entries)
            self._counts[channel_id] += len(entries) // 2
            self._message_count += len(entries) // 2
        self._stream.write(body)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=offset, chunk_length=chunk_length,
            message_index_offsets=index_offsets, message_index_length=len(body) - chunk_length,
            compression=self._compression, compressed_size=len(compressed),
            uncompressed_size=len(data)))
        self._start = self._chunk_start if self._start is None else min(self._start,
                                                                         self._chunk_start)
        self._end = self._chunk_end if self._end is None else max(self._end, self._chunk_end)
        self._new_chunk()

    def add_metadata(self, name: str, data: dict) -> None:
        self.flush_chunk()
        builder = RecordBuilder()
        Metadata(name=name, metadata=data).write(builder)
        record = bytes(builder.end())
        self._metadata_indexes.append(MetadataIndex(offset=self._stream.tell(),
                                                    length=len(record), name=name))
        self._metadata_count += 1
        self._stream.write(record)

    def finish(self) -> None:
        """The last chunk, the data end and the summary (mcap's Writer's, same order)."""
        self.flush_chunk()  # schemas / channels without a message after them: summary only
        builder = RecordBuilder()
        DataEnd(0).write(builder)
        self._stream.write(bytes(builder.end()))
        summary_start = self._stream.tell()
        summary, offsets = RecordBuilder(), []

        def group(opcode, records) -> None:
            begin = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                         group_length=summary.count - begin))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [Statistics(
            message_count=self._message_count, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=self._metadata_count, chunk_count=len(self._chunk_indexes),
            message_start_time=self._start or 0, message_end_time=self._end or 0,
            channel_message_counts={c.id: self._counts[c.id] for c in self._channels
                                    if self._counts[c.id]})])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = bytes(summary.end())
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start),
                         zlib.crc32(data))
        footer = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offset_start,
               summary_crc=crc).write(footer)
        self._stream.write(data + bytes(footer.end()) + MAGIC)
