"""Reading the CDR of the contract's message types without rclpy: tables, strings, the clock.

The view gets the raw bytes a `raw=True` subscription (or a recording) holds: a 4-byte
encapsulation header (byte 1: 1 little endian, 0 big endian), then the fields, each aligned to
its size counted from the end of the header (XCDR1). A table (std_msgs/Float64MultiArray) is
`layout.dim` (label, size, stride each), `layout.data_offset`, then the float64 data.
`TableReader` reads one topic's tables and keeps the layout bytes of the last one: a row of the
same layout (every 100 Hz message of a run) is then one prefix comparison and one unpack.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

from metro_ato.errors import MessageError

_HEADER_BYTES = 4


def _endian(data: bytes, topic: str) -> str:
    if len(data) < _HEADER_BYTES or data[0] != 0 or data[1] not in (0, 1):
        raise MessageError(f"{topic}: {bytes(data[:4])!r} is not allowed as a CDR header: "
                           "expected plain CDR (00 00 or 00 01)")
    return "<" if data[1] == 1 else ">"


class _Cursor:
    """Reads aligned CDR fields after the header."""

    def __init__(self, data: bytes, topic: str) -> None:
        self.data, self.topic = data, topic
        self.endian = _endian(data, topic)
        self.pos = _HEADER_BYTES

    def _align(self, size: int) -> None:
        self.pos += -(self.pos - _HEADER_BYTES) % size

    def uint32(self) -> int:
        self._align(4)
        if self.pos + 4 > len(self.data):
            raise MessageError(f"{self.topic}: the message ends inside a field "
                               f"({len(self.data)} bytes)")
        (value,) = struct.unpack_from(self.endian + "I", self.data, self.pos)
        self.pos += 4
        return value

    def string(self) -> str:
        size = self.uint32()
        end = self.pos + size
        if size < 1 or end > len(self.data):
            raise MessageError(f"{self.topic}: a string of {size} bytes does not fit in the "
                               f"{len(self.data)}-byte message")
        text = bytes(self.data[self.pos:end - 1]).decode("utf-8", errors="replace")
        self.pos = end
        return text

    def float64s(self, count: int) -> tuple[float, ...]:
        self._align(8)
        end = self.pos + 8 * count
        if end > len(self.data):
            raise MessageError(f"{self.topic}: {count} float64 values do not fit in the "
                               f"{len(self.data)}-byte message")
        values = struct.unpack_from(f"{self.endian}{count}d", self.data, self.pos)
        self.pos = end
        return values


@dataclass(frozen=True)
class Table:
    """One labelled table: the field names (dim[1] label split at ',') and its rows."""

    rows_label: str
    fields: tuple[str, ...]
    rows: tuple[tuple[float, ...], ...]


def read_table(data: bytes, topic: str = "table") -> Table:
    """A serialized Float64MultiArray of the contract's two-dimension layout as a Table."""
    cursor = _Cursor(data, topic)
    dims = []
    for _ in range(cursor.uint32()):
        dims.append((cursor.string(), cursor.uint32(), cursor.uint32()))
    offset = cursor.uint32()
    count = cursor.uint32()
    values = cursor.float64s(count)
    if len(dims) != 2 or offset != 0 or dims[0][1] * dims[1][1] != count:
        raise MessageError(f"{topic}: layout {[(d[0], d[1]) for d in dims]} with {count} values "
                           f"and offset {offset} is not allowed: expected rows x fields, "
                           "offset 0")
    k = dims[1][1]
    fields = tuple(dims[1][0].split(","))
    if len(fields) != k:
        raise MessageError(f"{topic}: {k} columns but {len(fields)} field names "
                           f"({dims[1][0]!r})")
    rows = tuple(values[i:i + k] for i in range(0, count, k))
    return Table(dims[0][0], fields, rows)


class TableReader:
    """The rows of one topic's tables; one row of a known layout is read with one unpack."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self._prefix = b""
        self._row: struct.Struct | None = None
        self.fields: tuple[str, ...] = ()

    def row(self, data: bytes) -> tuple[float, ...]:
        """The single row of a one-row table (MessageError for anything else)."""
        row = self._row
        if row is not None and len(data) == len(self._prefix) + row.size \
                and data.startswith(self._prefix):
            return row.unpack_from(data, len(self._prefix))
        table = self.table(data)
        if len(table.rows) != 1:
            raise MessageError(f"{self.topic}: {len(table.rows)} rows are not allowed: "
                               "expected one")
        k = len(table.fields)
        size = 8 * k
        self._prefix = bytes(data[:len(data) - size])
        self._row = struct.Struct(("<" if data[1] == 1 else ">") + f"{k}d")
        return table.rows[0]

    def table(self, data: bytes) -> Table:
        """The whole table; `fields` keeps its field names."""
        table = read_table(data, self.topic)
        self.fields = table.fields
        return table


def read_string(data: bytes, topic: str = "string") -> str:
    """The text of a serialized std_msgs/String."""
    return _Cursor(data, topic).string()


def read_clock_ns(data: bytes, topic: str = "/clock") -> int:
    """The time in ns of a serialized rosgraph_msgs/Clock (builtin_interfaces/Time)."""
    cursor = _Cursor(data, topic)
    sec = cursor.uint32()
    nanosec = cursor.uint32()
    if sec >= 2 ** 31:  # sec is an int32
        sec -= 2 ** 32
    return sec * 1_000_000_000 + nanosec
