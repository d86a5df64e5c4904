"""The struct-based CDR path of the 100 Hz topics (RowCodec.encode_cdr / decode_cdr, clock_cdr)
against rclpy's own serialization: same values both ways, same checks as the message path."""
from __future__ import annotations

import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from metro_ato.nodes.contract import topic
from metro_ato.nodes.messages import MessageError, RowCodec, clock_cdr

TOPICS = ("train/state", "train/command")


def _row(name: str, step: int = 7) -> tuple[float, ...]:
    k = len(topic(name).fields)
    return (float(step),) + tuple(0.01 * step + 1.25 * i - 3.0 for i in range(1, k))


@pytest.mark.parametrize("name", TOPICS)
def test_encode_cdr_deserializes_to_the_contract_table(name):
    codec = RowCodec(name)
    values = _row(name)
    msg = deserialize_message(codec.encode_cdr(values), Float64MultiArray)
    assert [d.label for d in msg.layout.dim] == ["rows", ",".join(topic(name).fields)]
    assert [(d.size, d.stride) for d in msg.layout.dim] == [(1, len(values)),
                                                             (len(values), len(values))]
    assert msg.layout.data_offset == 0
    assert tuple(msg.data) == values


@pytest.mark.parametrize("name", TOPICS)
def test_decode_cdr_reads_what_rclpy_serializes(name):
    """rclpy leaves alignment padding undefined: the fast path must ignore it."""
    codec = RowCodec(name)
    for step in (0, 1, 12345):
        values = _row(name, step)
        data = serialize_message(codec.encode(values))
        assert tuple(codec.decode_cdr(data)) == values
        assert tuple(codec.decode_cdr(codec.encode_cdr(values))) == values
        padded = bytearray(codec.encode_cdr(values))
        padded[17:20] = b"\xab\xcd\xef"  # the padding after "rows\0"
        assert tuple(codec.decode_cdr(bytes(padded))) == values


def test_decode_cdr_applies_the_finiteness_checks():
    strict, lenient = RowCodec("train/state"), RowCodec(
        "train/state", allow_non_finite=("s_measured_m", "v_measured_mps"))
    fields = topic("train/state").fields
    values = list(_row("train/state"))
    values[fields.index("v_measured_mps")] = math.nan
    data = RowCodec("train/state").encode_cdr(values)
    assert math.isnan(lenient.decode_cdr(data)[fields.index("v_measured_mps")])
    with pytest.raises(MessageError, match="v_measured_mps = nan is not allowed"):
        strict.decode_cdr(data)
    values[fields.index("v_mps")] = math.inf
    with pytest.raises(MessageError, match="v_mps = inf is not allowed"):
        lenient.decode_cdr(RowCodec("train/state").encode_cdr(values))


def _table(labels: str, rows: int, data: list[float]) -> bytes:
    msg = Float64MultiArray()
    k = len(labels.split(","))
    msg.layout.dim = [MultiArrayDimension(label="rows", size=rows, stride=rows * k),
                      MultiArrayDimension(label=labels, size=k, stride=k)]
    msg.data = data
    return serialize_message(msg)


def test_decode_cdr_falls_back_to_the_precise_messages():
    codec = RowCodec("train/command")
    fields = topic("train/command").fields
    with pytest.raises(MessageError, match="layout labels"):
        codec.decode_cdr(_table(",".join(reversed(fields)), 1, [0.0] * len(fields)))
    with pytest.raises(MessageError, match="2 rows are not allowed"):
        codec.decode_cdr(_table(",".join(fields), 2, [0.0] * 2 * len(fields)))
    with pytest.raises(MessageError, match="expected a serialized Float64MultiArray"):
        codec.decode_cdr(b"\x00\x01\x00\x00\xff\xff\xff\xff")
    with pytest.raises(MessageError, match="3 values, the contract has 6"):
        codec.encode_cdr((1.0, 2.0, 3.0))


@pytest.mark.parametrize("time_ns", [0, 10_000_000, 147_890_000_000, 2**31 * 10**9 - 1])
def test_clock_cdr_is_the_serialized_clock(time_ns):
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(time_ns, 1_000_000_000)
    assert clock_cdr(time_ns) == serialize_message(msg)
    back = deserialize_message(clock_cdr(time_ns), Clock)
    assert back.clock.sec * 1_000_000_000 + back.clock.nanosec == time_ns
