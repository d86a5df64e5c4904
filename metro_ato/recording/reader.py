"""Read rosbag2-style MCAP recordings, including files whose writer never finished.

A finished file ends with a footer and the magic; its summary gives topics, counts and times.
A file whose recorder was killed (SIGKILL, power loss) has neither: it is read record by record
up to the end of the last complete record, the truncation is reported (`truncated`, `warnings`,
and a `TruncatedRecordingWarning` when messages are read), and counts and times are computed
from the messages found. Messages come in file order (rosbag2's default read order), decoded
with `mcap_ros2.decoder.DecoderFactory`, together with their raw CDR bytes.
"""
from __future__ import annotations

import io
import os
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from mcap.exceptions import EndOfFile, McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Header, Message, Schema
from mcap_ros2.decoder import DecoderFactory

try:
    from zstandard import ZstdError
except ImportError:   # pragma: no cover - mcap then cannot read zstd chunks at all
    class ZstdError(Exception):
        pass

from metro_ato.errors import MetroAtoError
from metro_ato.recording.qos import QosSpec, parse_offered_qos
from metro_ato.recording.records import iter_records

MAGIC = b"\x89MCAP0\r\n"
_OPCODE_HEADER, _OPCODE_FOOTER = 0x01, 0x02
_FOOTER_RECORD_BYTES = 1 + 8 + 20
# what reading a damaged record raises (CRC mismatch is a ValueError; lz4 raises RuntimeError)
_DAMAGE_ERRORS = (McapError, ValueError, RuntimeError, struct.error, EOFError, ZstdError)


class TruncatedRecordingWarning(UserWarning):
    """The recording has no footer/summary (its writer did not finish); read up to its end."""


@dataclass(frozen=True)
class RecordedMessage:
    """One message as recorded: where, when, decoded, and its raw CDR bytes."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    msg: Any           # mcap_ros2 decoded message (attribute access like the ROS type)
    data: bytes        # raw CDR, 4-byte encapsulation header included


@dataclass(frozen=True)
class TopicSummary:
    """One channel of a recording."""

    topic: str
    type_name: str
    message_count: int
    offered_qos: tuple[QosSpec, ...]
    type_hash: str
    message_encoding: str
    schema_encoding: str


@dataclass(frozen=True)
class RecordingSummary:
    """What a recording holds; `truncated` when its writer did not finish."""

    path: Path
    profile: str
    library: str
    topics: dict[str, TopicSummary]
    message_count: int
    start_time_ns: int | None
    end_time_ns: int | None
    chunk_count: int
    truncated: bool
    readable_bytes: int
    file_bytes: int
    warnings: tuple[str, ...] = field(default=())

    @property
    def counts(self) -> dict[str, int]:
        return {name: t.message_count for name, t in self.topics.items()}

    @property
    def types(self) -> dict[str, str]:
        return {name: t.type_name for name, t in self.topics.items()}

    @property
    def duration_s(self) -> float:
        if self.start_time_ns is None or self.end_time_ns is None:
            return 0.0
        return (self.end_time_ns - self.start_time_ns) * 1e-9


class _BoundedReader:
    """Reads a file up to `limit` bytes, so a truncated tail ends in a clean EndOfFile."""

    def __init__(self, stream: io.BufferedReader, limit: int) -> None:
        self._stream, self._left = stream, limit

    def read(self, size: int = -1) -> bytes:
        size = self._left if size < 0 else min(size, self._left)
        data = self._stream.read(size) if size else b""
        self._left -= len(data)
        return data


def _open(path: Path) -> io.BufferedReader:
    try:
        return open(path, "rb")
    except FileNotFoundError:
        raise MetroAtoError(f"{path}: no such recording") from None
    except IsADirectoryError:
        raise MetroAtoError(f"{path}: is a directory, expected an .mcap file") from None
    except OSError as error:
        raise MetroAtoError(f"{path}: cannot read: {error.strerror}") from None


def _scan_complete_records(stream: io.BufferedReader, size: int) -> tuple[int, bool]:
    """(end of the last complete top-level record, whether a footer was among them)."""
    position = len(MAGIC)
    while position + 9 <= size:
        stream.seek(position)
        opcode, length = struct.unpack("<BQ", stream.read(9))
        end = position + 9 + length
        if end > size:
            break
        position = end
        if opcode == _OPCODE_FOOTER:
            return position, True
    return position, False


class RecordingReader:
    """A recording opened for reading; see `summary()` and `messages()`."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        with _open(self.path) as stream:
            size = os.fstat(stream.fileno()).st_size
            start = stream.read(len(MAGIC))
            if size == 0:
                raise MetroAtoError(f"{self.path}: empty file, not an MCAP recording")
            if start != MAGIC[:len(start)] or (len(start) < len(MAGIC) and size >= len(MAGIC)):
                raise MetroAtoError(f"{self.path}: not an MCAP file (starts with {start[:8]!r}, "
                                    f"expected the MCAP magic {MAGIC!r})")
            self.file_bytes = size
            self.complete = self._has_footer(stream, size)
            if self.complete:
                self.readable_bytes = size
            else:
                self.readable_bytes, _ = _scan_complete_records(stream, size) if size >= 8 \
                    else (size, False)
            header_ok = self._check_header(stream, size)
        self.warnings: list[str] = []
        if not self.complete:
            lost = self.file_bytes - self.readable_bytes
            self.warnings.append(
                f"{self.path}: truncated recording: no footer/summary (the recorder did not "
                f"finish, e.g. it was killed); reading up to the last complete record "
                f"({self.readable_bytes} of {self.file_bytes} bytes); messages the recorder "
                "still held in its open chunk were never written")
        if not header_ok:
            self.warnings.append(f"{self.path}: no complete header record: the file holds "
                                 "no messages")
        self._decoders = DecoderFactory()

    @property
    def truncated(self) -> bool:
        return not self.complete

    @staticmethod
    def _has_footer(stream: io.BufferedReader, size: int) -> bool:
        if size < 2 * len(MAGIC) + _FOOTER_RECORD_BYTES:
            return False
        stream.seek(size - len(MAGIC) - _FOOTER_RECORD_BYTES)
        tail = stream.read(len(MAGIC) + _FOOTER_RECORD_BYTES)
        opcode, length = struct.unpack("<BQ", tail[:9])
        return tail[-len(MAGIC):] == MAGIC and opcode == _OPCODE_FOOTER and length == 20

    def _check_header(self, stream: io.BufferedReader, size: int) -> bool:
        if size < len(MAGIC) + 9:
            return False
        stream.seek(len(MAGIC))
        opcode, length = struct.unpack("<BQ", stream.read(9))
        if opcode != _OPCODE_HEADER:
            raise MetroAtoError(f"{self.path}: not a valid MCAP file: the first record has "
                                f"opcode {opcode:#04x}, expected a header (0x01)")
        return len(MAGIC) + 9 + length <= size

    # -- records ------------------------------------------------------------------------------
    def records(self) -> Iterator[Any]:
        """Every record in file order (chunks opened, message indexes skipped: `records.py`),
        stopping cleanly at a truncated end."""
        with _open(self.path) as stream:
            source = _BoundedReader(stream, self.readable_bytes)
            iterator = iter_records(source)
            while True:
                try:
                    record = next(iterator)
                except StopIteration:
                    return
                except EndOfFile:
                    if self.complete:
                        raise MetroAtoError(f"{self.path}: ends inside a record although it "
                                            "has a footer: the file is damaged") from None
                    return
                except _DAMAGE_ERRORS as error:
                    self.warnings.append(f"{self.path}: damaged record after "
                                         f"{self.readable_bytes - source._left} bytes "
                                         f"({type(error).__name__}: {error}); reading stopped")
                    return
                yield record

    def _channel_summaries(self, schemas: dict[int, Schema], channels: dict[int, Channel],
                           counts: dict[int, int]) -> dict[str, TopicSummary]:
        topics: dict[str, TopicSummary] = {}
        for channel in channels.values():
            schema = schemas.get(channel.schema_id)
            try:
                qos = parse_offered_qos(channel.metadata.get("offered_qos_profiles", ""),
                                        f"{self.path}: channel {channel.topic}: "
                                        "offered_qos_profiles")
            except MetroAtoError as error:
                self.warnings.append(str(error))
                qos = ()
            topics[channel.topic] = TopicSummary(
                topic=channel.topic, type_name=schema.name if schema else "",
                message_count=counts.get(channel.id, 0), offered_qos=qos,
                type_hash=channel.metadata.get("topic_type_hash", ""),
                message_encoding=channel.message_encoding,
                schema_encoding=schema.encoding if schema else "")
        return topics

    def summary(self) -> RecordingSummary:
        """Topics, types, counts, first/last log time, QoS per channel, truncation."""
        if self.complete:
            found = self._summary_section()
            if found is not None:
                return found
        header: Header | None = None
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] = {}
        start = end = None
        total = chunks = 0
        with _open(self.path) as stream:   # count chunks without opening them
            chunks = self._count_chunks(stream)
        for record in self.records():
            if isinstance(record, Message):
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                total += 1
                start = record.log_time if start is None else min(start, record.log_time)
                end = record.log_time if end is None else max(end, record.log_time)
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Header):
                header = record
        topics = self._channel_summaries(schemas, channels, counts)
        return RecordingSummary(
            self.path, header.profile if header else "", header.library if header else "",
            topics, total, start, end, chunks, self.truncated, self.readable_bytes,
            self.file_bytes, tuple(self.warnings))

    def _count_chunks(self, stream: io.BufferedReader) -> int:
        count, position = 0, len(MAGIC)
        while position + 9 <= self.readable_bytes:
            stream.seek(position)
            opcode, length = struct.unpack("<BQ", stream.read(9))
            count += opcode == 0x06
            position += 9 + length
        return count

    def _summary_section(self) -> RecordingSummary | None:
        try:
            with _open(self.path) as stream:
                reader = SeekingReader(stream)
                header = reader.get_header()
                summary = reader.get_summary()
        except (McapError, ValueError, struct.error) as error:
            self.warnings.append(f"{self.path}: unreadable summary section ({error}); "
                                 "counting the messages instead")
            return None
        if summary is None or summary.statistics is None:
            return None
        stats = summary.statistics
        topics = self._channel_summaries(summary.schemas, summary.channels,
                                         dict(stats.channel_message_counts))
        has_messages = stats.message_count > 0
        return RecordingSummary(
            self.path, header.profile, header.library, topics, stats.message_count,
            stats.message_start_time if has_messages else None,
            stats.message_end_time if has_messages else None, stats.chunk_count, False,
            self.readable_bytes, self.file_bytes, tuple(self.warnings))

    # -- messages -----------------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None,
                 decode: bool = True) -> Iterator[RecordedMessage]:
        """Messages in file order, optionally only those on `topics`; `decode=False` leaves
        `msg` None (a replayer republishing the raw bytes needs no decoding)."""
        wanted = None if topics is None else ({topics} if isinstance(topics, str) else
                                              set(topics))
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, Callable[[bytes], Any] | None] = {}
        for record in self.records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise MetroAtoError(f"{self.path}: message on unknown channel id "
                                        f"{record.channel_id} (no channel record before it)")
                if wanted is not None and channel.topic not in wanted:
                    continue
                schema = schemas.get(channel.schema_id)
                if not decode:
                    decoders[channel.id] = None
                elif channel.id not in decoders:
                    decoders[channel.id] = self._decoder(channel, schema)
                decoder = decoders[channel.id]
                yield RecordedMessage(
                    channel.topic, schema.name if schema else "", record.log_time,
                    record.publish_time, record.sequence,
                    self._decode(decoder, channel, record), record.data)

    def _decoder(self, channel: Channel, schema: Schema | None) -> Callable[[bytes], Any] | None:
        try:
            decoder = self._decoders.decoder_for(channel.message_encoding, schema)
        except (McapError, ValueError) as error:
            raise MetroAtoError(f"{self.path}: channel {channel.topic}: schema "
                                f"{schema.name if schema else '-'} cannot be parsed: {error}") \
                from None
        if decoder is None:
            self.warnings.append(f"{self.path}: channel {channel.topic}: encoding "
                                 f"{channel.message_encoding!r} with schema encoding "
                                 f"{schema.encoding if schema else 'none'!r} is not decodable "
                                 "(expected cdr + ros2msg); msg is None, data is raw")
        return decoder

    def _decode(self, decoder: Callable[[bytes], Any] | None, channel: Channel,
                record: Message) -> Any:
        if decoder is None:
            return None
        try:
            return decoder(record.data)
        except Exception as error:   # any decoder failure is a damaged message
            raise MetroAtoError(f"{self.path}: message on {channel.topic} at log time "
                                f"{record.log_time} ns cannot be decoded: "
                                f"{type(error).__name__}: {error}") from None


def summarize_recording(path: str | os.PathLike) -> RecordingSummary:
    """The summary of a recording (finished or truncated)."""
    return RecordingReader(path).summary()


def read_recording(path: str | os.PathLike, topics: Iterable[str] | None = None,
                   decode: bool = True) -> Iterator[RecordedMessage]:
    """Iterate the (decoded) messages of a recording; warns (TruncatedRecordingWarning) and
    reads up to the last complete record when the file is truncated."""
    reader = RecordingReader(path)
    if reader.truncated:
        warnings.warn(reader.warnings[0], TruncatedRecordingWarning, stacklevel=2)
    return reader.messages(topics, decode)
