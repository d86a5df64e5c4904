"""A chunked MCAP file written record by record, with a cheap path for messages.

`mcap.writer.Writer` builds a `Message` object, a statistics update and six small writes into a
`BytesIO` per message; here a message is one `struct.pack` and two appends to the open chunk,
plus two appends to its channel's index (cheaper per message: BENCHMARKS.md, recording).
Everything else (schemas, channels, chunks, indexes, the summary) is rare and written with
`mcap.records`. The layout is the one `mcap.writer.Writer` produces with its defaults: schemas
and channels inside the first chunk that follows them, one message index per channel after each
chunk, then data end, the summary (schemas, channels, statistics, chunk indexes, summary
offsets), the footer with its CRC, and the magic.
"""
from __future__ import annotations

import struct
import sys
import zlib
from array import array
from typing import Callable, Protocol

# Compressors are imported with the module (as mcap.writer does), not at the first chunk, so no
# import stalls a running recording.
import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")        # opcode, length, channel, sequence, log, publish
_MESSAGE_FIXED_BYTES = 2 + 4 + 8 + 8
_MESSAGE_INDEX = struct.Struct("<BQHI")    # opcode, length, channel, records byte length
_FOOTER_PREFIX = struct.Struct("<BQQQ")    # opcode, length, summary start, offsets start


COMPRESSORS: dict[str, tuple[str, Callable[[bytes], bytes] | None]] = {
    "zstd": ("zstd", zstandard.compress), "lz4": ("lz4", lz4.frame.compress),
    "none": ("", None)}


class _Stream(Protocol):
    def write(self, data: bytes) -> int: ...
    def tell(self) -> int: ...


def _record(record) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class ChunkedMcapFile:
    """Writes an MCAP file to `stream` (anything with `write` and `tell`): `add_schema`,
    `add_channel`, `add_message` (the hot path), `flush_chunk` to hand the open chunk to the
    stream, `finish` for the summary and footer. Not thread-safe: the caller locks."""

    def __init__(self, stream: _Stream, compression: str = "zstd", profile: str = "",
                 library: str = "") -> None:
        self._stream = stream
        self._compression, self._compress = COMPRESSORS[compression]
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start_ns = self._chunk_end_ns = 0
        self._index: dict[int, array] = {}       # channel id -> [log time, offset, ...]
        # The summary's chunk index records, serialised as each chunk is written: a long
        # recording keeps one of about 200 bytes per chunk instead of its record objects.
        self._chunk_index_records = bytearray()
        self._chunks_written = 0
        self._counts: dict[int, int] = {}
        self._flushed_messages = 0
        self._start_ns = self._end_ns = 0
        stream.write(MAGIC + _record(Header(profile=profile, library=library)))

    # -- records ------------------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._chunk += _record(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: dict[str, str]) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata))
        self._channels.append(channel)
        self._chunk += _record(channel)
        return channel.id

    def add_message(self, channel_id: int, sequence: int, log_time_ns: int,
                    publish_time_ns: int, data: bytes) -> int:
        """Append one message to the open chunk (values already checked by the caller);
        returns the open chunk's size in bytes."""
        chunk = self._chunk
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = array("Q")
        index.append(log_time_ns)
        index.append(len(chunk))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIXED_BYTES + len(data), channel_id,
                               sequence, log_time_ns, publish_time_ns)
        chunk += data
        if self._chunk_messages:
            if log_time_ns < self._chunk_start_ns:
                self._chunk_start_ns = log_time_ns
            elif log_time_ns > self._chunk_end_ns:
                self._chunk_end_ns = log_time_ns
        else:
            self._chunk_start_ns = self._chunk_end_ns = log_time_ns
        self._chunk_messages += 1
        return len(chunk)

    @property
    def chunk_bytes(self) -> int:
        """Uncompressed size of the open chunk."""
        return len(self._chunk)

    @property
    def chunk_messages(self) -> int:
        return self._chunk_messages

    @property
    def chunk_count(self) -> int:
        return self._chunks_written

    @property
    def flushed_message_count(self) -> int:
        """Messages in chunks already written to the stream."""
        return self._flushed_messages

    @property
    def message_count(self) -> int:
        return self._flushed_messages + self._chunk_messages

    @property
    def time_range_ns(self) -> tuple[int, int] | None:
        """(first, last) log time of all messages, or None before the first."""
        if not self._chunk_messages:
            return (self._start_ns, self._end_ns) if self._flushed_messages else None
        if not self._flushed_messages:
            return self._chunk_start_ns, self._chunk_end_ns
        return (min(self._start_ns, self._chunk_start_ns), max(self._end_ns, self._chunk_end_ns))

    # -- chunks -------------------------------------------------------------------------------
    def flush_chunk(self) -> bool:
        """Write the open chunk and its message indexes in one `write`; False if it holds no
        message (schemas and channels then wait for the next one, as in mcap's writer)."""
        if not self._chunk_messages:
            return False
        data = bytes(self._chunk)
        compressed = data if self._compress is None else self._compress(data)
        chunk = _record(Chunk(compression=self._compression, data=compressed,
                              message_start_time=self._chunk_start_ns,
                              message_end_time=self._chunk_end_ns,
                              uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data)))
        start = self._stream.tell()
        pieces, offsets, position = [chunk], {}, start + len(chunk)
        for channel_id, index in self._index.items():
            if sys.byteorder != "little":
                index.byteswap()
            records = index.tobytes()
            pieces.append(_MESSAGE_INDEX.pack(Opcode.MESSAGE_INDEX, 6 + len(records),
                                              channel_id, len(records)) + records)
            offsets[channel_id] = position
            position += len(pieces[-1])
            self._counts[channel_id] = self._counts.get(channel_id, 0) + len(index) // 2
        self._stream.write(b"".join(pieces))
        self._chunk_index_records += _record(ChunkIndex(
            message_start_time=self._chunk_start_ns, message_end_time=self._chunk_end_ns,
            chunk_start_offset=start, chunk_length=len(chunk),
            message_index_offsets=offsets, message_index_length=position - start - len(chunk),
            compression=self._compression, compressed_size=len(compressed),
            uncompressed_size=len(data)))
        self._chunks_written += 1
        self._start_ns, self._end_ns = self.time_range_ns
        self._flushed_messages += self._chunk_messages
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._index = {}
        return True

    def finish(self) -> None:
        """Write the open chunk, data end, the summary, the footer and the magic."""
        self.flush_chunk()
        self._stream.write(_record(DataEnd(data_section_crc=0)))
        summary_start = self._stream.tell()
        statistics = Statistics(
            message_count=self._flushed_messages, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0, metadata_count=0,
            chunk_count=self._chunks_written, message_start_time=self._start_ns,
            message_end_time=self._end_ns, channel_message_counts=dict(self._counts))
        summary = bytearray()
        offsets = []
        groups = ((Opcode.SCHEMA, b"".join(_record(r) for r in self._schemas)),
                  (Opcode.CHANNEL, b"".join(_record(r) for r in self._channels)),
                  (Opcode.STATISTICS, _record(statistics)),
                  (Opcode.CHUNK_INDEX, bytes(self._chunk_index_records)))
        for opcode, group in groups:
            if group:
                offsets.append(SummaryOffset(group_opcode=opcode,
                                             group_start=summary_start + len(summary),
                                             group_length=len(group)))
                summary += group
        summary_offset_start = summary_start + len(summary)
        summary += b"".join(_record(o) for o in offsets)
        crc = zlib.crc32(_FOOTER_PREFIX.pack(Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                             summary_offset_start), zlib.crc32(summary))
        footer = _record(Footer(summary_start=summary_start,
                                summary_offset_start=summary_offset_start, summary_crc=crc))
        self._stream.write(bytes(summary) + footer + MAGIC)
