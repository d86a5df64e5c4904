"""Conversions between std_msgs messages and core values, following the topic contract.

Float64MultiArray tables: dim[0] rows (labelled `rows@<run id>`, `nodes/identity.py`), dim[1]
columns labelled with the field names joined by ",". `table_from_msg` checks the layout and the
values and raises MessageError (the node logs it and keeps running) on anything malformed, and
ForeignMessage on a message of another run.
"""
from __future__ import annotations

import json
import math
import operator
import re
import struct
from array import array
from typing import Any, Sequence

import numpy as np
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from metro_ato.errors import MessageError
from metro_ato.nodes.contract import topic
from metro_ato.nodes.identity import (
    ForeignMessage,
    accepts,
    is_rows_label,
    rows_label,
    run_id_of_rows_label,
)


def table_msg(topic_name: str, rows: np.ndarray | Sequence[Sequence[float]],
              run_id: str = "") -> Float64MultiArray:
    """A table of `rows` for `topic_name`, of run `run_id`."""
    fields = topic(topic_name).fields
    data = np.asarray(rows, dtype=float)
    if data.ndim == 1:
        data = data.reshape(1, -1)
    if data.shape[1] != len(fields):
        raise MessageError(f"{topic_name}: {data.shape[1]} columns, the contract has "
                           f"{len(fields)} ({', '.join(fields)})")
    msg = Float64MultiArray()
    n, k = data.shape
    msg.layout.dim = [MultiArrayDimension(label=rows_label(run_id), size=n, stride=n * k),
                      MultiArrayDimension(label=",".join(fields), size=k, stride=k)]
    msg.layout.data_offset = 0
    msg.data = data.ravel().tolist()
    return msg


def table_from_msg(topic_name: str, msg: Float64MultiArray, *, run_id: str = "",
                   allow_non_finite: Sequence[str] = ()) -> np.ndarray:
    """The rows of a table message as an (n, k) array, validated against the contract;
    ForeignMessage when it is not of run `run_id` ('' = any run)."""
    fields = topic(topic_name).fields
    dims = list(msg.layout.dim)
    if len(dims) != 2 or not is_rows_label(dims[0].label) or dims[1].label != ",".join(fields):
        labels = [d.label for d in dims]
        raise MessageError(f"{topic_name}: layout labels {labels} are not allowed: expected "
                           f"['rows@<run id>', {','.join(fields)!r}]")
    found = run_id_of_rows_label(dims[0].label)
    if not accepts(run_id, found):
        raise ForeignMessage(topic_name, found)
    n, k = int(dims[0].size), int(dims[1].size)
    if k != len(fields) or msg.layout.data_offset != 0 or len(msg.data) != n * k or n < 1:
        raise MessageError(f"{topic_name}: shape {n}x{k} with {len(msg.data)} values and offset "
                           f"{msg.layout.data_offset} is not allowed: expected rows x "
                           f"{len(fields)} values, offset 0")
    data = np.asarray(msg.data, dtype=float).reshape(n, k)
    check = [i for i, f in enumerate(fields) if f not in allow_non_finite]
    finite = np.isfinite(data[:, check])
    if not np.all(finite):
        row, col = np.argwhere(~finite)[0]
        bad = [fields[i] for i in check if not np.all(np.isfinite(data[:, i]))]
        raise MessageError(f"{topic_name}: {fields[check[col]]} = {data[row, check[col]]} (row "
                           f"{row}) is not allowed: expected a finite number (non-finite values "
                           f"in {', '.join(bad)})")
    return data


CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: plain CDR, little endian, no options
_CLOCK_CDR = struct.Struct("<4siI")  # rosgraph_msgs/Clock: builtin_interfaces/Time sec, nanosec


def clock_cdr(time_ns: int) -> bytes:
    """A rosgraph_msgs/Clock message at `time_ns`, serialized (what a raw publisher sends)."""
    sec, nanosec = divmod(time_ns, 1_000_000_000)
    return _CLOCK_CDR.pack(CDR_LE, sec, nanosec)


def clock_ns_from_cdr(data: bytes) -> int:
    """The time in ns of a serialized rosgraph_msgs/Clock (from a raw subscription)."""
    if len(data) == _CLOCK_CDR.size and data[:2] == CDR_LE[:2]:
        _, sec, nanosec = _CLOCK_CDR.unpack(data)
    else:  # another encoding (big endian): let rclpy read it
        stamp = deserialize_message(bytes(data), ClockMsg).clock
        sec, nanosec = stamp.sec, stamp.nanosec
    return sec * 1_000_000_000 + nanosec


def _row_table_cdr(rows: str, label: str,
                   k: int) -> tuple[bytes, tuple[tuple[int, int], ...]]:
    """The CDR of a one-row Float64MultiArray up to its k values, and the byte spans that carry
    data: the rest is alignment padding, which serializers leave undefined (ROS2_NOTES.md).
    Alignment counts from the end of the 4-byte encapsulation header (XCDR1)."""
    body = bytearray()
    spans: list[list[int]] = []

    def put(data: bytes) -> None:
        start = len(body) + 4
        if spans and spans[-1][1] == start:
            spans[-1][1] += len(data)
        else:
            spans.append([start, start + len(data)])
        body.extend(data)

    def align(n: int) -> None:
        body.extend(bytes(-len(body) % n))

    def uint32(x: int) -> None:
        align(4)
        put(struct.pack("<I", x))

    def string(text: str) -> None:
        raw = text.encode() + b"\x00"
        uint32(len(raw))
        put(raw)

    uint32(2)                                    # layout.dim: two dimensions
    string(rows), uint32(1), uint32(k)           # label, size, stride
    string(label), uint32(k), uint32(k)
    uint32(0)                                    # layout.data_offset
    uint32(k)                                    # data: k float64, 8-byte aligned
    align(8)
    return CDR_LE + bytes(body), ((0, 2),) + tuple((a, b) for a, b in spans)


class RowCodec:
    """Fast one-row tables for the 100 Hz topics (state, command): a prebuilt layout, plain
    floats, the same checks as `table_from_msg`. `encode_cdr`/`decode_cdr` work on the
    serialized bytes of raw publishers and subscriptions, which skips building message objects.
    Rows of run `run_id` match the prebuilt layout byte for byte; any other run's take the slow
    path and raise ForeignMessage."""

    def __init__(self, topic_name: str, allow_non_finite: Sequence[str] = (),
                 run_id: str = "") -> None:
        self.topic_name = topic_name
        self.run_id = run_id
        self.fields = topic(topic_name).fields
        self._label = ",".join(self.fields)
        self._k = len(self.fields)
        self._check = [i for i, f in enumerate(self.fields) if f not in allow_non_finite]
        self._dims = [MultiArrayDimension(label=rows_label(run_id), size=1, stride=self._k),
                      MultiArrayDimension(label=self._label, size=self._k, stride=self._k)]
        self._cdr_prefix, spans = _row_table_cdr(rows_label(run_id), self._label, self._k)
        self._cdr_values = struct.Struct(f"<{self._k}d")
        self._cdr_size = len(self._cdr_prefix) + self._cdr_values.size
        # One C call checks the layout: the data spans literally, any byte in the padding.
        pattern, end = b"", 0
        for start, stop in spans:
            pattern += b"." * (start - end) + re.escape(self._cdr_prefix[start:stop])
            end = stop
        self._cdr_layout = re.compile(pattern, re.DOTALL)
        self._checked = operator.itemgetter(*self._check) if self._check else None

    def encode(self, values: Sequence[float]) -> Float64MultiArray:
        if len(values) != self._k:
            raise MessageError(f"{self.topic_name}: {len(values)} values, the contract has "
                               f"{self._k} ({self._label})")
        msg = Float64MultiArray()
        msg.layout.dim = self._dims
        msg.data = array("d", values)
        return msg

    def decode(self, msg: Float64MultiArray) -> list[float]:
        dims = msg.layout.dim
        data = msg.data
        if len(dims) == 2 and is_rows_label(dims[0].label):
            found = run_id_of_rows_label(dims[0].label)
            if not accepts(self.run_id, found):
                raise ForeignMessage(self.topic_name, found)
        if (len(dims) != 2 or dims[1].label != self._label or dims[0].size != 1
                or dims[1].size != self._k or len(data) != self._k or msg.layout.data_offset):
            if len(dims) == 2 and dims[0].size > 1:
                raise MessageError(f"{self.topic_name}: {dims[0].size} rows are not allowed: "
                                   "expected one")
            return table_from_msg(self.topic_name, msg,
                                  run_id=self.run_id)[0].tolist()  # its precise message
        row = data.tolist()
        for i in self._check:
            x = row[i]
            if x - x != 0.0:  # NaN or infinite
                raise MessageError(f"{self.topic_name}: {self.fields[i]} = {x} is not allowed: "
                                   "expected a finite number")
        return row


    def _check_finite(self, row: Sequence[float]) -> None:
        for i in self._check:
            x = row[i]
            if x - x != 0.0:  # NaN or infinite
                raise MessageError(f"{self.topic_name}: {self.fields[i]} = {x} is not allowed: "
                                   "expected a finite number")

    def encode_cdr(self, values: Sequence[float]) -> bytes:
        """The serialized message of one row (for `publisher.publish(bytes)`)."""
        if len(values) != self._k:
            raise MessageError(f"{self.topic_name}: {len(values)} values, the contract has "
                               f"{self._k} ({self._label})")
        return self._cdr_prefix + self._cdr_values.pack(*values)

    def decode_cdr(self, data: bytes) -> Sequence[float]:
        """The row of a serialized message (from a `raw=True` subscription), checked like
        `decode`. Anything but the expected little-endian layout (big endian, other shapes,
        garbage) takes the slow path: deserialize, then `decode` for its precise message."""
        if len(data) == self._cdr_size and self._cdr_layout.match(data) is not None:
            row = self._cdr_values.unpack_from(data, len(self._cdr_prefix))
            if self._checked is not None:
                total = sum(self._checked(row)) if len(self._check) > 1 else self._checked(row)
                if total - total != 0.0:  # a NaN or an infinity among them (or an overflow)
                    self._check_finite(row)
            return row
        try:
            msg = deserialize_message(bytes(data), Float64MultiArray)
        except Exception as exc:  # rclpy raises its own error types for malformed CDR
            raise MessageError(f"{self.topic_name}: {len(data)} bytes are not allowed: "
                               f"expected a serialized Float64MultiArray ({exc})") from None
        return self.decode(msg)


def record(topic_name: str, row: np.ndarray) -> dict[str, float]:
    return dict(zip(topic(topic_name).fields, (float(x) for x in row)))


def json_msg(payload: dict[str, Any], run_id: str = "") -> String:
    """A JSON object message (non-finite numbers as null), of run `run_id`."""
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v
    body = {k: clean(v) for k, v in payload.items()}
    if run_id:
        body["run_id"] = run_id
    return String(data=json.dumps(body))


def json_from_msg(topic_name: str, msg: String, run_id: str = "") -> dict[str, Any]:
    """The JSON object of a message; ForeignMessage when it is not of run `run_id`."""
    try:
        value = json.loads(msg.data)
    except json.JSONDecodeError as exc:
        raise MessageError(f"{topic_name}: invalid JSON ({exc.msg} at line {exc.lineno}, "
                           f"column {exc.colno}) is not allowed: expected a JSON object") from None
    except RecursionError:
        raise MessageError(f"{topic_name}: JSON nested too deeply is not allowed: expected a "
                           "flat JSON object") from None
    except ValueError:  # an integer of more than 4300 digits
        raise MessageError(f"{topic_name}: a JSON number too long to read is not allowed: "
                           "expected numbers of at most 4300 digits") from None
    if not isinstance(value, dict):
        raise MessageError(f"{topic_name}: JSON {type(value).__name__} is not allowed: "
                           "expected an object")
    found = value.get("run_id")
    found = found if isinstance(found, str) else None
    if not accepts(run_id, found):
        raise ForeignMessage(topic_name, found)
    return value
