"""recording/records.py against mcap's StreamReader: the same records (but the message
indexes) from our writer and mcap's, every compression; damage is found."""
from __future__ import annotations

import io

import pytest
from mcap.exceptions import EndOfFile
from mcap.records import MessageIndex
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap.writer import CompressionType, Writer

from metro_ato.recording.records import iter_records
from tests.recording.test_mcap_file import _messages, _write_ours, _write_theirs


def _theirs_chunked(messages, compression) -> bytes:
    stream = io.BytesIO()
    writer = Writer(stream, compression=compression, chunk_size=700)
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
    for topic in ("/a", "/b"):
        writer.register_channel(topic, "cdr", schema, {"k": topic})
    for channel, seq, log, pub, data in messages:
        writer.add_message(1 + channel % 2, log, data, pub, seq)
    writer.add_metadata("m", {"a": "b"})
    writer.add_attachment(5, 6, "x.txt", "text/plain", b"attached")
    writer.finish()
    return stream.getvalue()


def _files():
    messages = _messages(500)
    yield "ours zstd", _write_ours("zstd", messages, 64)
    yield "ours lz4", _write_ours("lz4", messages, 64)
    yield "ours none", _write_ours("none", messages, 64)
    yield "theirs unchunked", _write_theirs(messages)
    for compression in (CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE):
        yield f"theirs {compression}", _theirs_chunked(messages, compression)


@pytest.mark.parametrize("name,data", list(_files()), ids=[n for n, _ in _files()])
def test_same_records_as_mcaps_stream_reader(name, data):
    expected = [r for r in StreamReader(io.BytesIO(data), validate_crcs=True,
                                        record_size_limit=None).records
                if not isinstance(r, MessageIndex)]
    found = list(iter_records(io.BytesIO(data)))
    assert found == expected
    assert sum(type(r).__name__ == "Message" for r in found) == 500


def test_a_flipped_byte_in_a_chunk_fails_its_crc():
    data = bytearray(_write_ours("none", _messages(200), 64))
    at = data.index(bytes([0, 1, 0, 0]) + bytes(30))   # inside a message of the first chunk
    data[at + 10] ^= 0xFF
    with pytest.raises(CRCValidationError):
        list(iter_records(io.BytesIO(bytes(data))))


def test_a_cut_file_ends_in_end_of_file():
    data = _write_ours("zstd", _messages(200), 64)
    with pytest.raises(EndOfFile):
        list(iter_records(io.BytesIO(data[:len(data) // 2])))
