"""Record every sample type, read it back with mcap_ros2 (our reader) and with rosbags."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    QosDurability,
    QosHistory,
    QosReliability,
)

from metro_ato.errors import MetroAtoError
from metro_ato.recording import (
    QosSpec,
    Rosbag2McapWriter,
    parse_offered_qos,
    read_recording,
    summarize_recording,
    type_definition,
)

from .samples import TOPICS, as_plain, same_values, serialized

STEPS = 40
STEP_NS = 10_000_000
LATENCY_NS = 250_000


def _record(path: Path, steps: int = STEPS, **options) -> dict[str, list]:
    """Write `steps` rounds over every sample topic; returns the messages sent per topic."""
    sent: dict[str, list] = {topic: [] for topic in TOPICS}
    with Rosbag2McapWriter(path, **options) as writer:
        for topic, (type_name, _, qos) in TOPICS.items():
            writer.add_topic(topic, type_name, qos)
        for step in range(steps):
            for topic in TOPICS:
                msg, data = serialized(topic, step)
                publish = 1_000_000_000 + step * STEP_NS
                writer.write(topic, data, publish + LATENCY_NS, publish)
                sent[topic].append(msg)
        assert writer.counts == {topic: steps for topic in TOPICS}
    return sent


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("roundtrip") / "run.mcap"
    return path, _record(path)


def test_our_reader_returns_every_message_with_values_times_and_sequence(recording):
    path, sent = recording
    received: dict[str, list] = {topic: [] for topic in TOPICS}
    for message in read_recording(path):
        received[message.topic].append(message)
    for topic, messages in received.items():
        assert len(messages) == STEPS, topic
        for step, (message, original) in enumerate(zip(messages, sent[topic])):
            assert same_values(as_plain(message.msg), as_plain(original)), (topic, step)
            assert message.type_name == TOPICS[topic][0]
            assert message.publish_time_ns == 1_000_000_000 + step * STEP_NS
            assert message.log_time_ns == message.publish_time_ns + LATENCY_NS
            assert message.sequence == step + 1
            assert message.data[:4] == b"\x00\x01\x00\x00"   # CDR little endian header kept


def test_labelled_multiarray_layout_survives(recording):
    path, _ = recording
    grid = next(m.msg for m in read_recording(path, topics=["/train/grid"]))
    assert [d.label for d in grid.layout.dim] == ["row", "column"]
    assert [(d.size, d.stride) for d in grid.layout.dim] == [(2, 6), (3, 3)]
    assert grid.layout.data_offset == 1 and grid.data[1:] == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]


def test_rosbags_reads_the_same_values_counts_and_qos(recording):
    path, sent = recording
    with AnyReader([path]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        assert set(by_topic) == set(TOPICS)
        assert reader.message_count == STEPS * len(TOPICS)
        assert reader.start_time == 1_000_000_000 + LATENCY_NS
        for topic, (type_name, _, qos) in TOPICS.items():
            connection = by_topic[topic]
            assert connection.msgtype == type_name and connection.msgcount == STEPS
            assert connection.ext.serialization_format == "cdr"
            (offered,) = connection.ext.offered_qos_profiles
            assert offered.depth == qos.depth
            assert offered.history == QosHistory[qos.history.upper()]
            assert offered.reliability == QosReliability[qos.reliability.upper()]
            assert offered.durability == QosDurability[qos.durability.upper()]
            assert (offered.deadline.sec, offered.deadline.nsec) == (9223372036, 854775807)
        index = {topic: 0 for topic in TOPICS}
        for connection, timestamp, raw in reader.messages():
            decoded = reader.deserialize(raw, connection.msgtype)
            step = index[connection.topic]
            assert same_values(as_plain(decoded), as_plain(sent[connection.topic][step]))
            assert timestamp == 1_000_000_000 + step * STEP_NS + LATENCY_NS
            index[connection.topic] += 1
        assert index == {topic: STEPS for topic in TOPICS}


def test_file_layout_is_what_rosbag2_writes(recording):
    path, _ = recording
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == "ros2"
        assert list(reader.iter_metadata()) == []          # no optional 'rosbag2' record
    schemas = {s.name: s for s in summary.schemas.values()}
    assert sorted(schemas) == sorted({t for t, _, _ in TOPICS.values()})   # one per type
    for name, schema in schemas.items():
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == type_definition(name).schema_text
    for channel in summary.channels.values():
        type_name, _, qos = TOPICS[channel.topic]
        assert channel.message_encoding == "cdr"
        assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert channel.metadata["topic_type_hash"] == type_definition(type_name).type_hash
        assert parse_offered_qos(channel.metadata["offered_qos_profiles"]) == (qos,)
    stats = summary.statistics
    assert stats.message_count == STEPS * len(TOPICS) and stats.chunk_count >= 1
    assert all(index.compression == "zstd" for index in summary.chunk_indexes)


def test_summary_reports_topics_types_counts_times_and_qos(recording):
    path, _ = recording
    summary = summarize_recording(path)
    assert not summary.truncated and summary.warnings == ()
    assert summary.counts == {topic: STEPS for topic in TOPICS}
    assert summary.types == {topic: spec[0] for topic, spec in TOPICS.items()}
    assert summary.start_time_ns == 1_000_000_000 + LATENCY_NS
    assert summary.end_time_ns == 1_000_000_000 + (STEPS - 1) * STEP_NS + LATENCY_NS
    assert summary.duration_s == pytest.approx((STEPS - 1) * 0.01)
    assert summary.topics["/line/profile_status"].offered_qos == (
        QosSpec("reliable", "transient_local", 1),)
    assert summary.profile == "ros2"


def test_topic_filter(recording):
    path, _ = recording
    topics = {m.topic for m in read_recording(path, topics=["/clock", "/plant/stopped"])}
    assert topics == {"/clock", "/plant/stopped"}
    assert sum(1 for _ in read_recording(path, topics="/clock")) == STEPS


@pytest.mark.parametrize("compression", ["lz4", "none"])
def test_other_compressions_and_small_chunks(tmp_path, compression):
    path = tmp_path / "run.mcap"
    sent = _record(path, steps=60, compression=compression, chunk_size_bytes=2048)
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert len(summary.chunk_indexes) > 5
    assert {c.compression for c in summary.chunk_indexes} == {"" if compression == "none"
                                                              else compression}
    states = [m.msg for m in read_recording(path, topics=["/train/state"])]
    assert [list(m.data) for m in states] == [list(m.data) for m in sent["/train/state"]]


def test_several_publishers_and_no_publisher_info(tmp_path):
    path = tmp_path / "run.mcap"
    offers = (QosSpec("reliable", "transient_local", 1), QosSpec("best_effort", "volatile", 0,
                                                                 "unknown"))
    with Rosbag2McapWriter(path) as writer:
        writer.add_topic("/a", "std_msgs/msg/String", offers)
        writer.add_topic("/b", "std_msgs/String")    # short type name, no QoS known
        writer.write("/b", serialized("/line/profile_status", 0)[1], 5)
    summary = summarize_recording(path)
    assert summary.topics["/a"].offered_qos == offers
    assert summary.topics["/b"].offered_qos == () and summary.topics["/b"].type_name == \
        "std_msgs/msg/String"
    assert summary.counts == {"/a": 0, "/b": 1}
    with AnyReader([path]) as reader:
        assert {c.topic: len(c.ext.offered_qos_profiles) for c in reader.connections} == \
            {"/a": 2, "/b": 0}


def test_close_is_idempotent_and_later_writes_fail(tmp_path):
    path = tmp_path / "run.mcap"
    writer = Rosbag2McapWriter(path)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.write("/clock", serialized("/clock", 1)[1], 10)
    writer.close()
    size = path.stat().st_size
    writer.close()
    assert path.stat().st_size == size and writer.closed
    with pytest.raises(MetroAtoError, match="closed"):
        writer.write("/clock", serialized("/clock", 2)[1], 20)
    assert summarize_recording(path).counts == {"/clock": 1}


def test_close_from_a_signal_handler_inside_write_waits_for_the_write(tmp_path):
    """A handler that calls close() while write() runs (simulated by the clock the writer
    reads inside write) must not finish the file half-way through that message."""
    path = tmp_path / "run.mcap"
    calls = {"n": 0}

    def clock_that_closes() -> float:
        calls["n"] += 1
        if calls["n"] == 3:
            writer.close()                   # re-entrant, as from a signal handler
            assert not writer.closed        # deferred to the end of the interrupted write
        return 0.0

    writer = Rosbag2McapWriter(path, clock=clock_that_closes)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    for step in range(5):
        try:
            writer.write("/clock", serialized("/clock", step)[1], step)
        except MetroAtoError:
            break
    assert writer.closed
    summary = summarize_recording(path)
    assert not summary.truncated
    assert summary.counts["/clock"] == writer.message_count
    assert [m.log_time_ns for m in read_recording(path)] == list(range(writer.message_count))


def test_library_works_with_rclpy_and_message_packages_blocked(tmp_path):
    path = tmp_path / "blocked.mcap"
    code = f"""
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("rclpy", "std_msgs", "rosgraph_msgs", "builtin_interfaces"):
            raise ImportError("blocked import of " + name)
sys.meta_path.insert(0, Block())
from metro_ato.recording import Rosbag2McapWriter, QosSpec, read_recording
with Rosbag2McapWriter({str(path)!r}) as w:
    w.add_topic("/flag", "std_msgs/msg/Bool", QosSpec())
    w.write("/flag", bytes([0, 1, 0, 0, 1]), 7)
(m,) = read_recording({str(path)!r})
print(m.topic, m.msg.data, "rclpy" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["/flag", "True", "False"]


def test_raw_reading_without_decoding(recording):
    path, _ = recording
    raw = list(read_recording(path, topics=["/train/state"], decode=False))
    decoded = list(read_recording(path, topics=["/train/state"]))
    assert len(raw) == STEPS and all(m.msg is None for m in raw)
    assert [m.data for m in raw] == [m.data for m in decoded]


def test_writer_rejects_bad_input_with_clear_errors(tmp_path):
    path = tmp_path / "run.mcap"
    clock_bytes = serialized("/clock", 1)[1]
    with Rosbag2McapWriter(path) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        cases = [
            (lambda: writer.write("/clok", clock_bytes, 1), r"'/clok' is not registered.*/clock"),
            (lambda: writer.write("/clock", b"\x01\x02", 1), r"2 bytes starting 0102.*CDR"),
            (lambda: writer.write("/clock", b"{\"sec\": 1}", 1), r"starting 7b22.*CDR"),
            (lambda: writer.write("/clock", clock_bytes, -1), r"log_time_ns = -1"),
            (lambda: writer.write("/clock", clock_bytes, 1.5), r"log_time_ns = 1.5"),
            (lambda: writer.write("/clock", clock_bytes, 1, 2**64), r"publish_time_ns = 1844"),
            (lambda: writer.write("/clock", clock_bytes, 1, sequence=-3), r"sequence = -3"),
            (lambda: writer.add_topic("clock", "rosgraph_msgs/msg/Clock"), r"absolute ROS name"),
            (lambda: writer.add_topic("/clock", "std_msgs/msg/String"),
             r"already recorded as rosgraph_msgs/msg/Clock"),
            (lambda: writer.add_topic("/x", "std_msgs/msg/Strin"), r"did you mean"),
        ]
        for action, message in cases:
            with pytest.raises(MetroAtoError, match=message):
                action()
        writer.write("/clock", bytearray(clock_bytes), 3)        # bytes-like data is fine
        assert writer.add_topic("/clock", "rosgraph_msgs/Clock").channel_id == 1
    assert summarize_recording(path).counts == {"/clock": 1}     # nothing bad was written
    with pytest.raises(MetroAtoError, match="already exists"):
        Rosbag2McapWriter(path)
    with pytest.raises(MetroAtoError, match="does not exist"):
        Rosbag2McapWriter(tmp_path / "missing" / "run.mcap")
    for options, field in (({"chunk_size_bytes": 10}, "chunk_size_bytes"),
                           ({"compression": "gzip"}, "compression"),
                           ({"max_chunk_age_s": 0}, "max_chunk_age_s")):
        with pytest.raises(MetroAtoError, match=f"Rosbag2McapWriter.{field}"):
            Rosbag2McapWriter(tmp_path / "other.mcap", **options)


def test_age_trigger_closes_chunks_of_a_slow_stream(tmp_path):
    now = {"t": 0.0}
    writer = Rosbag2McapWriter(tmp_path / "slow.mcap", clock=lambda: now["t"])
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    for step in range(12):                     # one message every 0.3 s: far below 48 KiB
        writer.write("/clock", serialized("/clock", step)[1], step)
        now["t"] += 0.3
    # a chunk closes at the first write >= 1 s after its first message: messages 1-5 (0-1.2 s)
    # and 6-10 (1.5-2.7 s); 11 and 12 wait in the open chunk
    assert writer.chunk_count == 2 and writer.durable_message_count == 10
    assert not writer.flush_if_due()           # the open chunk is only 0.6 s old
    now["t"] += 5.0
    assert writer.flush_if_due() and writer.durable_message_count == 12
    assert not writer.flush_if_due()
    writer.close()
    assert not writer.flush_if_due()

