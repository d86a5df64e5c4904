"""The fast MCAP writer (recording/mcap_file.py) against mcap's own writer and readers: the same
messages, valid message and chunk indexes, statistics and summary offsets."""
from __future__ import annotations

import io
import struct

import pytest
import zstandard
from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, MessageIndex, SummaryOffset
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from metro_ato.recording.mcap_file import ChunkedMcapFile


class _Stream(io.BytesIO):
    """BytesIO with the interface ChunkedMcapFile needs (write, tell)."""


def _messages(n: int) -> list[tuple[int, int, int, int, bytes]]:
    """(channel, sequence, log time, publish time, data); log times not monotonic."""
    out = []
    for k in range(n):
        channel = 1 + k % 3
        log = 1_000 * k + (500 if k % 7 == 3 else 0)
        out.append((channel, k // 3 + 1, log, log + 17, bytes([0, 1, 0, 0]) + bytes(k % 50)))
    return out


def _write_ours(compression: str, messages, chunk_every: int) -> bytes:
    stream = _Stream()
    mcap = ChunkedMcapFile(stream, compression, profile="ros2", library="test")
    schema = mcap.add_schema("std_msgs/msg/String", "ros2msg", b"string data")
    for topic in ("/a", "/b", "/c"):
        mcap.add_channel(topic, "cdr", schema, {"offered_qos_profiles": "", "k": topic})
    for i, (channel, seq, log, pub, data) in enumerate(messages):
        mcap.add_message(channel, seq, log, pub, data)
        if (i + 1) % chunk_every == 0:
            assert mcap.flush_chunk()
    assert mcap.message_count == len(messages)
    mcap.finish()
    return stream.getvalue()


def _write_theirs(messages) -> bytes:
    stream = io.BytesIO()
    writer = Writer(stream, compression=CompressionType.NONE)
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
    for topic in ("/a", "/b", "/c"):
        writer.register_channel(topic, "cdr", schema, {"offered_qos_profiles": "", "k": topic})
    for channel, seq, log, pub, data in messages:
        writer.add_message(channel, log, data, pub, seq)
    writer.finish()
    return stream.getvalue()


def _read(data: bytes):
    reader = make_reader(io.BytesIO(data))
    messages = [(c.id, m.sequence, m.log_time, m.publish_time, m.data)
                for _, c, m in reader.iter_messages(log_time_order=False)]
    return reader, messages


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_same_messages_channels_and_statistics_as_mcaps_writer(compression):
    messages = _messages(1000)
    ours, theirs = _read(_write_ours(compression, messages, 128)), _read(_write_theirs(messages))
    assert ours[1] == theirs[1] == messages
    summary, reference = ours[0].get_summary(), theirs[0].get_summary()
    assert ours[0].get_header().profile == "ros2"
    assert summary.statistics.message_count == 1000
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) == 8
    for field in ("message_count", "schema_count", "channel_count", "message_start_time",
                  "message_end_time", "channel_message_counts"):
        assert getattr(summary.statistics, field) == getattr(reference.statistics, field), field
    assert {i: (c.topic, c.metadata) for i, c in summary.channels.items()} == \
        {i: (c.topic, c.metadata) for i, c in reference.channels.items()}
    # time-ordered and windowed reads go through the chunk indexes
    ordered = [m.log_time for _, _, m in ours[0].iter_messages(log_time_order=True)]
    assert ordered == sorted(log for _, _, log, _, _ in messages)
    window = [m.log_time for _, _, m in ours[0].iter_messages(starting_at=500_000,
                                                               ending_before=600_000)]
    assert window == [t for t in ordered if 500_000 <= t < 600_000]


def test_message_and_chunk_indexes_point_at_their_records():
    data = _write_ours("zstd", _messages(700), 100)
    records = list(StreamReader(io.BytesIO(data), emit_chunks=True).records)
    chunk, checked, chunk_offsets = None, 0, []
    offset = 8  # records follow the magic; walk them to know each one's file offset
    positions = {}
    while offset < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, offset)
        positions.setdefault(opcode, []).append(offset)
        offset += 9 + length
    for record in records:
        if isinstance(record, Chunk):
            chunk = zstandard.decompress(record.data, max_output_size=record.uncompressed_size)
            chunk_offsets.append(positions[0x06][len(chunk_offsets)])
        elif isinstance(record, MessageIndex):
            for log_time, at in record.records:
                opcode, _, channel, _, log, _ = struct.unpack_from("<BQHIQQ", chunk, at)
                assert (opcode, channel, log) == (0x05, record.channel_id, log_time)
                checked += 1
    assert checked == 700
    summary_indexes = [r for r in records if isinstance(r, ChunkIndex)]
    assert [i.chunk_start_offset for i in summary_indexes] == chunk_offsets
    for index in summary_indexes:
        for channel, at in index.message_index_offsets.items():
            assert at in positions[0x07]
            assert struct.unpack_from("<H", data, at + 9)[0] == channel
    offsets = [r for r in records if isinstance(r, SummaryOffset)]
    assert {o.group_opcode for o in offsets} == {0x03, 0x04, 0x0B, 0x08}
    for group in offsets:
        assert data[group.group_start] == group.group_opcode


def test_an_empty_file_and_one_without_messages_are_valid():
    for topics in ((), ("/a",)):
        stream = _Stream()
        mcap = ChunkedMcapFile(stream, "zstd", profile="ros2")
        if topics:
            mcap.add_channel("/a", "cdr", mcap.add_schema("x/msg/Y", "ros2msg", b""), {})
        assert not mcap.flush_chunk()
        mcap.finish()
        reader, messages = _read(stream.getvalue())
        assert messages == []
        assert reader.get_summary().statistics.message_count == 0
        assert len(reader.get_summary().channels) == len(topics)
