"""Write raw serialized ROS 2 messages to MCAP exactly as rosbag2's MCAP storage plugin does.

Header profile `ros2`; one `ros2msg` schema per type (`schema.type_definition`); one channel per
topic with message encoding `cdr` and metadata `offered_qos_profiles` + `topic_type_hash`;
messages are the CDR bytes a `raw=True` subscription delivers (4-byte encapsulation header
included) with log time = receive time and publish time = send time, in ns. Chunks are
compressed (zstd by default, as rosbag2's `zstd_fast` preset; lz4 or none on request), and the
summary (schemas, channels, statistics, chunk indexes) is written on `close()`; the records
themselves are written by `mcap_file.ChunkedMcapFile` (a message costs one struct pack there,
~6x cheaper than in `mcap.writer.Writer`). The optional
`rosbag2` metadata record is not written: rosbag2 parses it strictly and takes counts and times
from the statistics record anyway.

Crash safety: the file is written in place (no `.part` rename) through an unbuffered file, and a
chunk is handed to the OS as soon as it is closed, which happens when it holds `chunk_size_bytes`
of records or its first message is `max_chunk_age_s` old (wall clock, checked on every write
and by `flush_if_due()`). After SIGKILL everything up to the last closed chunk is readable
(`reader.py` reads it and says the file is truncated); at most one open chunk is lost.
"""
from __future__ import annotations

import io
import os
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator

from metro_ato import __version__
from metro_ato.errors import MetroAtoError, require
from metro_ato.recording.mcap_file import COMPRESSORS, ChunkedMcapFile
from metro_ato.recording.qos import QosSpec, format_offered_qos, parse_offered_qos
from metro_ato.recording.schema import TypeDefinition, canonical_type_name, type_definition

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
LIBRARY = f"metro_ato-recording/{__version__}"
COMPRESSIONS = tuple(COMPRESSORS)
# 48 KiB close a chunk about every second of a 10 ms control loop's streams (the figures:
# BENCHMARKS.md, recording, from scripts/bench_recording.py).
DEFAULT_CHUNK_SIZE_BYTES = 48 * 1024
DEFAULT_MAX_CHUNK_AGE_S = 1.0
_UINT64_MAX = 2**64 - 1


def _checked_ns(topic: str, name: str, value: object) -> int:
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= _UINT64_MAX:
        return int(value)
    raise MetroAtoError(f"message on {topic!r}: {name} = {value!r} is not allowed: expected "
                        "an integer number of ns in [0, 2^64)")


class _DirectFile:
    """An unbuffered file for the MCAP writer: every write reaches the OS at once."""

    def __init__(self, path: Path, fsync: bool) -> None:
        self._file = io.FileIO(path, "w")
        self._position = 0
        self._fsync = fsync

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            written = self._file.write(view)
            view = view[written:]
        self._position += len(data)
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        if self._fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic: its channel, type and the QoS its publishers offered."""

    topic: str
    channel_id: int
    definition: TypeDefinition
    offered_qos: tuple[QosSpec, ...]

    @property
    def type_name(self) -> str:
        return self.definition.type_name


class Rosbag2McapWriter:
    """Record raw CDR messages into a rosbag2-compatible MCAP file at `path`.

    `add_topic(...)` once per topic, `write(topic, data, log_time_ns, publish_time_ns)` per
    message, `close()` at the end (idempotent; use it in `finally` or as a context manager).
    Thread-safe. A `close()` reached from a signal handler that interrupted `write()` in the same
    thread is deferred to the end of that write, so the file is never finished half-way through
    a record.
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
                 max_chunk_age_s: float | None = DEFAULT_MAX_CHUNK_AGE_S,
                 compression: str = "zstd", fsync_chunks: bool = False,
                 overwrite: bool = False, clock: Callable[[], float] = time.monotonic) -> None:
        owner = "Rosbag2McapWriter"
        require(isinstance(chunk_size_bytes, int) and 1024 <= chunk_size_bytes <= 2**30,
                "chunk_size_bytes", chunk_size_bytes, "an integer in [1024, 2^30]", owner)
        require(max_chunk_age_s is None or (isinstance(max_chunk_age_s, (int, float))
                                            and 0.0 < max_chunk_age_s <= 3600.0),
                "max_chunk_age_s", max_chunk_age_s, "None or a number in (0, 3600] s", owner)
        require(compression in COMPRESSIONS, "compression", compression,
                f"one of {', '.join(COMPRESSIONS)}", owner)
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise MetroAtoError(f"{self.path}: already exists (pass overwrite=True to replace it)")
        if not self.path.parent.is_dir():
            raise MetroAtoError(f"{self.path}: directory {self.path.parent} does not exist")
        self.chunk_size_bytes = chunk_size_bytes
        self.max_chunk_age_s = max_chunk_age_s
        self.compression = compression
        self._clock = clock
        self._lock = threading.RLock()
        self._busy_thread: int | None = None
        self._close_requested = False
        self._closed = False
        self._topics: dict[str, TopicInfo] = {}
        self._schema_ids: dict[str, int] = {}
        self._counts: dict[str, int] = {}
        self._durable_message_count = 0
        self._chunk_count = 0
        self._open_chunk_since: float | None = None   # clock() at the open chunk's first message
        try:
            self._file = _DirectFile(self.path, fsync_chunks)
        except OSError as error:
            raise MetroAtoError(f"{self.path}: cannot create: {error.strerror}") from None
        # Chunks are closed here (size, age, flush), so the number of messages already handed
        # to the OS is always known.
        self._mcap = ChunkedMcapFile(self._file, compression, profile=PROFILE, library=LIBRARY)

    # -- topics -------------------------------------------------------------------------------
    def add_topic(self, topic: str, type_name: str,
                  offered_qos: QosSpec | Iterable[QosSpec] | str = (),
                  definition: TypeDefinition | None = None) -> TopicInfo:
        """Register `topic` of `type_name` (e.g. `std_msgs/msg/String`); returns its TopicInfo.

        `offered_qos` are the profiles its publishers offered (one QosSpec or several), or
        an `offered_qos_profiles` YAML text kept verbatim (e.g. copied from another recording).
        `definition` overrides the schema looked up from the installed `.msg` files.
        Registering the same topic again with the same type returns the existing channel.
        """
        if not isinstance(topic, str) or not topic.startswith("/") or topic.endswith("/") \
                or any(c.isspace() for c in topic):
            raise MetroAtoError(f"topic {topic!r} is not allowed: expected an absolute ROS name "
                                "such as '/train/state'")
        canonical = canonical_type_name(type_name)
        if isinstance(offered_qos, str):
            profiles = parse_offered_qos(offered_qos, f"topic {topic}: offered_qos")
            qos_text = offered_qos
        else:
            profiles = ((offered_qos,) if isinstance(offered_qos, QosSpec)
                        else tuple(offered_qos))
            qos_text = format_offered_qos(profiles)
        with self._exclusive():
            existing = self._topics.get(topic)
            if existing is not None:
                if existing.type_name != canonical:
                    raise MetroAtoError(f"topic {topic!r} is already recorded as "
                                        f"{existing.type_name}, not {canonical}")
                return existing
            definition = definition or type_definition(canonical)
            schema_id = self._schema_ids.get(canonical)
            if schema_id is None:
                schema_id = self._mcap.add_schema(canonical, definition.schema_encoding,
                                                  definition.schema_data)
                self._schema_ids[canonical] = schema_id
            channel_id = self._mcap.add_channel(
                topic, MESSAGE_ENCODING, schema_id,
                {"offered_qos_profiles": qos_text, "topic_type_hash": definition.type_hash})
            info = TopicInfo(topic, channel_id, definition, profiles)
            self._topics[topic] = info
            self._counts[topic] = 0
            return info

    @property
    def topics(self) -> dict[str, TopicInfo]:
        return dict(self._topics)

    # -- messages -----------------------------------------------------------------------------
    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int | None = None) -> None:
        """Append one raw CDR message (with its 4-byte header) received on `topic`.

        `log_time_ns` is the receive time, `publish_time_ns` the send time (defaults to the
        receive time); `sequence` defaults to a per-topic counter starting at 1.
        """
        info = self._topics.get(topic)
        if info is None:
            raise MetroAtoError(f"topic {topic!r} is not registered: call add_topic first "
                                f"(registered: {', '.join(sorted(self._topics)) or 'none'})")
        payload = data if type(data) is bytes else bytes(data)
        if len(payload) < 4 or payload[0] or payload[1] > 3:  # CDR/PL_CDR, BE/LE
            raise MetroAtoError(
                f"message on {topic!r}: {len(payload)} bytes starting {payload[:4].hex() or '-'}"
                " is not allowed: expected serialized CDR with its 4-byte encapsulation header "
                "(as delivered by a raw=True subscription)")
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        if not (type(log_time_ns) is int and type(publish_time_ns) is int
                and 0 <= log_time_ns <= _UINT64_MAX and 0 <= publish_time_ns <= _UINT64_MAX):
            log_time_ns, publish_time_ns = (_checked_ns(topic, "log_time_ns", log_time_ns),
                                            _checked_ns(topic, "publish_time_ns",
                                                        publish_time_ns))
        with self._lock:   # inlined _exclusive(): this is the hot path
            self._busy_thread = threading.get_ident()
            try:
                if self._closed or self._close_requested:
                    self._check_open()
                count = self._counts[topic] + 1
                if sequence is None:
                    sequence = count
                elif type(sequence) is not int or not 0 <= sequence < 2**32:
                    raise MetroAtoError(f"message on {topic!r}: sequence = {sequence!r} is "
                                        "not allowed: expected an integer in [0, 2^32)")
                now = self._clock()
                since = self._open_chunk_since
                if since is None:
                    self._open_chunk_since = since = now
                size = self._mcap.add_message(info.channel_id, sequence, log_time_ns,
                                              publish_time_ns, payload)
                self._counts[topic] = count
                if size >= self.chunk_size_bytes or (
                        self.max_chunk_age_s is not None and now - since >= self.max_chunk_age_s):
                    self._close_chunk()
            finally:
                self._busy_thread = None
                if self._close_requested:
                    self._finish()

    @contextmanager
    def _exclusive(self, check_open: bool = True) -> Iterator[None]:
        """Hold the lock and mark this thread busy, so a close() from a signal handler that
        interrupts the block waits for its end instead of finishing the file half-way."""
        with self._lock:
            self._busy_thread = threading.get_ident()
            try:
                if check_open:
                    self._check_open()
                yield
            finally:
                self._busy_thread = None
                if self._close_requested:
                    self._finish()

    def _chunk_is_old(self) -> bool:
        return (self.max_chunk_age_s is not None and self._open_chunk_since is not None
                and self._clock() - self._open_chunk_since >= self.max_chunk_age_s)

    def _close_chunk(self) -> None:
        if self._mcap.flush_chunk():
            self._file.flush()   # fsync when asked for
            self._chunk_count += 1
            self._durable_message_count = self._mcap.flushed_message_count
        self._open_chunk_since = None

    def flush(self) -> None:
        """Close the open chunk now and hand it to the OS (e.g. before a risky operation)."""
        with self._exclusive():
            self._close_chunk()

    def flush_if_due(self) -> bool:
        """Close the open chunk if it is older than `max_chunk_age_s`; call it from a timer so
        a quiet stream is not held in memory. Returns whether a chunk was written."""
        with self._exclusive(check_open=False):
            if self._closed or self._close_requested or not self._chunk_is_old():
                return False
            self._close_chunk()
            return True

    # -- state --------------------------------------------------------------------------------
    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return dict(self._counts)

    @property
    def message_count(self) -> int:
        return self._mcap.message_count

    @property
    def durable_message_count(self) -> int:
        """Messages in closed chunks: what a reader still gets if the process is killed now."""
        return self._durable_message_count

    @property
    def chunk_count(self) -> int:
        return self._chunk_count

    @property
    def time_range_ns(self) -> tuple[int, int] | None:
        """(first, last) log time written, or None before the first message."""
        return self._mcap.time_range_ns

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self) -> None:
        if self._closed or self._close_requested:
            raise MetroAtoError(f"{self.path}: the recording is closed")

    # -- closing ------------------------------------------------------------------------------
    def close(self) -> None:
        """Write the last chunk, the summary and the footer; a second call does nothing."""
        if self._closed:
            return
        if self._busy_thread == threading.get_ident():
            self._close_requested = True   # re-entered from a signal handler: finish after it
            return
        with self._lock:
            self._finish()

    def _finish(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._mcap.chunk_messages:
            self._chunk_count += 1
        try:
            self._mcap.finish()
            self._durable_message_count = self._mcap.flushed_message_count
            self._file.flush()
        except OSError as error:
            raise MetroAtoError(f"{self.path}: could not finish the recording: "
                                f"{error.strerror}") from None
        finally:
            self._file.close()

    def __enter__(self) -> "Rosbag2McapWriter":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
