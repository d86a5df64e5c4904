"""Recordings that did not finish (SIGKILL, cut files, damage) and files that are not MCAP."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rosbags.highlevel import AnyReader, AnyReaderError

from metro_ato.errors import MetroAtoError
from metro_ato.recording import (
    Rosbag2McapWriter,
    TruncatedRecordingWarning,
    read_recording,
    recover_recording,
    summarize_recording,
)

from .samples import TOPICS, serialized

CHILD = Path(__file__).with_name("writer_child.py")
RATE_MSG_PER_S = 500.0


def _run_child(path: Path, rate: float, until_written: int, sig: int):
    """Start the writer subprocess, wait until it wrote `until_written` messages, send `sig`;
    returns (exit code, the `written durable` pairs it printed, its last line)."""
    child = subprocess.Popen([sys.executable, str(CHILD), str(path), str(rate)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pairs: list[tuple[int, int]] = []
    try:
        for line in child.stdout:
            written, durable = map(int, line.split())
            pairs.append((written, durable))
            if written >= until_written:
                child.send_signal(sig)
                break
        rest, err = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    lines = rest.split("\n")
    for line in lines:
        fields = line.split()
        if len(fields) == 2 and fields[0] != "closed":
            pairs.append((int(fields[0]), int(fields[1])))
    assert pairs, err
    return child.returncode, pairs, [line for line in lines if line][-1:], err


def test_sigkill_mid_run_keeps_everything_up_to_the_last_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    code, pairs, _, err = _run_child(path, RATE_MSG_PER_S, until_written=800,
                                     sig=signal.SIGKILL)
    assert code == -signal.SIGKILL, err
    written, durable = pairs[-1]
    summary = summarize_recording(path)
    assert summary.truncated
    assert "truncated recording" in summary.warnings[0] and str(path) in summary.warnings[0]
    with pytest.warns(TruncatedRecordingWarning, match="truncated"):
        messages = list(read_recording(path))
    readable = len(messages)
    # Exactly the messages of closed chunks survive: at least what was durable at the last
    # report, at most one more message (killed between a write and its report).
    assert durable <= readable <= written + 1
    assert readable in {d for _, d in pairs} | {written + 1}
    assert readable >= 400                       # the size/age trigger closed chunks
    lost = written - readable
    assert lost <= RATE_MSG_PER_S * 1.0 + 3      # at most ~1 s of messages at 500 msg/s
    assert summary.message_count == readable
    assert sum(summary.counts.values()) == readable
    # the survivors are the first `readable` messages, in order, decodable
    topics = ["/clock", "/train/state", "/train/command"]
    for index, message in enumerate(messages):
        step, slot = divmod(index, 3)
        assert message.topic == topics[slot]
        assert message.log_time_ns == step * 10_000_000
        if slot == 1:  # the decoded values too (the state carries its step last)
            assert message.msg.data[7] == step
    assert summary.topics["/clock"].offered_qos[0].reliability == "best_effort"


def test_sigterm_closes_the_file_from_the_signal_handler(tmp_path):
    path = tmp_path / "terminated.mcap"
    code, pairs, last, err = _run_child(path, 20_000.0, until_written=300, sig=signal.SIGTERM)
    assert code == 0, err
    assert last and last[0].startswith("closed")
    closed_count = int(last[0].split()[1])
    summary = summarize_recording(path)
    assert not summary.truncated and summary.warnings == ()
    assert summary.message_count == closed_count >= 300
    assert sum(1 for _ in read_recording(path)) == closed_count


def _chunks(path: Path) -> list[tuple[int, int, int]]:
    """(start offset, end offset, number of messages) of every chunk of a finished file."""
    result = []
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
        for index in summary.chunk_indexes:
            stream.seek(index.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(stream))
            count = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
            result.append((index.chunk_start_offset,
                           index.chunk_start_offset + index.chunk_length, count))
    return result


@pytest.fixture(scope="module")
def small_chunk_recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("cut") / "full.mcap"
    with Rosbag2McapWriter(path, chunk_size_bytes=2048) as writer:
        for topic, (type_name, _, qos) in TOPICS.items():
            writer.add_topic(topic, type_name, qos)
        for step in range(40):
            for topic in TOPICS:
                writer.write(topic, serialized(topic, step)[1], step * 1000 + 1)
    return path, [(m.topic, m.log_time_ns) for m in read_recording(path)]


def test_a_file_cut_anywhere_reads_the_messages_of_its_complete_chunks(small_chunk_recording,
                                                                       tmp_path):
    path, everything = small_chunk_recording
    data = path.read_bytes()
    chunks = _chunks(path)
    assert len(chunks) > 10
    cuts = sorted({8, 9, 20, len(data) - 1, len(data) - 30} | {
        end + delta for _, end, _ in chunks[::3] for delta in (-1, 0, 1)} | set(
        range(100, len(data), len(data) // 37)))
    cut_path = tmp_path / "cut.mcap"
    for cut in cuts:
        cut_path.write_bytes(data[:cut])
        expected = sum(count for _, end, count in chunks if end <= cut)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            got = [(m.topic, m.log_time_ns) for m in read_recording(cut_path)]
        assert got == everything[:expected], cut
        assert any(issubclass(w.category, TruncatedRecordingWarning) for w in caught), cut
        summary = summarize_recording(cut_path)
        assert summary.truncated and summary.message_count == expected, cut
        assert summary.readable_bytes <= cut == summary.file_bytes


def test_damaged_chunk_stops_reading_with_a_warning(small_chunk_recording, tmp_path):
    path, everything = small_chunk_recording
    chunks = _chunks(path)
    data = bytearray(path.read_bytes()[:chunks[5][1]])     # truncated after chunk 6
    third = chunks[2][0]
    assert chunks[2][1] - third > 200
    data[third + 80:third + 120] = b"\xff" * 40            # inside its compressed data
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    summary = summarize_recording(damaged)
    assert summary.truncated and any("damaged record" in w for w in summary.warnings)
    assert summary.message_count == chunks[0][2] + chunks[1][2]
    with pytest.warns(TruncatedRecordingWarning):
        got = [(m.topic, m.log_time_ns) for m in read_recording(damaged)]
    assert got == everything[:summary.message_count]


def test_killed_before_the_first_chunk_holds_no_messages(tmp_path):
    path = tmp_path / "early.mcap"
    writer = Rosbag2McapWriter(path)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.write("/clock", serialized("/clock", 0)[1], 1)   # still in the open chunk
    assert writer.durable_message_count == 0
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(path.read_bytes())                     # the file as SIGKILL leaves it
    writer.close()
    summary = summarize_recording(copy)
    assert summary.truncated and summary.message_count == 0 and summary.profile == "ros2"
    with pytest.warns(TruncatedRecordingWarning):
        assert list(read_recording(copy)) == []
    assert summarize_recording(path).message_count == 1


@pytest.mark.parametrize("content, message", [
    (b"rosbag2_bagfile_information:\n  version: 9\n", "not an MCAP file"),
    (b"SQLite format 3\x00" + bytes(100), "not an MCAP file"),
    (b"", "empty file"),
    (b"\x89MCAP0\r\n\x05" + bytes(40), "first record has opcode 0x05"),
])
def test_not_mcap_gives_a_clear_error_naming_the_file(tmp_path, content, message):
    path = tmp_path / "run.mcap"
    path.write_bytes(content)
    for action in (summarize_recording, lambda p: list(read_recording(p))):
        with pytest.raises(MetroAtoError, match=message) as error:
            action(path)
        assert str(path) in str(error.value)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(MetroAtoError, match="no such recording"):
        summarize_recording(tmp_path / "absent.mcap")
    with pytest.raises(MetroAtoError, match="is a directory"):
        list(read_recording(tmp_path))
    partial_magic = tmp_path / "tiny.mcap"
    partial_magic.write_bytes(b"\x89MCA")
    summary = summarize_recording(partial_magic)
    assert summary.truncated and summary.message_count == 0
    assert os.path.getsize(partial_magic) == summary.file_bytes == 4


def test_recovered_file_opens_in_rosbags_with_the_same_messages(small_chunk_recording,
                                                                tmp_path):
    path, everything = small_chunk_recording
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:path.stat().st_size // 2])
    with pytest.raises(AnyReaderError, match="end magic"):   # rosbags needs the footer
        with AnyReader([cut]) as reader:
            list(reader.messages())
    recovered = tmp_path / "recovered.mcap"
    source_summary = recover_recording(cut, recovered)
    assert source_summary.truncated
    summary = summarize_recording(recovered)
    assert not summary.truncated and summary.message_count == source_summary.message_count > 0
    original = {t.topic: t for t in summarize_recording(path).topics.values()}
    for topic, info in summary.topics.items():
        assert info.offered_qos == original[topic].offered_qos
        assert info.type_hash == original[topic].type_hash
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedRecordingWarning)
        ours = [(m.topic, m.log_time_ns, m.sequence, m.data) for m in read_recording(cut)]
    assert [(m.topic, m.log_time_ns, m.sequence, m.data)
            for m in read_recording(recovered)] == ours
    with AnyReader([recovered]) as reader:
        theirs = [(c.topic, t) for c, t, raw in reader.messages()
                  if reader.deserialize(raw, c.msgtype) is not None]
    assert theirs == [(topic, time) for topic, time, _, _ in ours]
    assert theirs == everything[:len(theirs)]
    with pytest.raises(MetroAtoError, match="into itself"):
        recover_recording(recovered, recovered, overwrite=True)
