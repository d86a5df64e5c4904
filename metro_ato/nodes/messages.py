"""Conversions between std_msgs messages and core values, following the topic contract.

Float64MultiArray tables: dim[0] rows, dim[1] columns labelled with the field names joined by
",". `table_from_msg` checks the layout and the values and raises MessageError (the node logs
it and keeps running) on anything malformed.
"""
from __future__ import annotations

import json
import math
from array import array
from typing import Any, Sequence

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from metro_ato.errors import MetroAtoError
from metro_ato.nodes.contract import topic


class MessageError(MetroAtoError):
    """A received message that does not follow the contract."""


def table_msg(topic_name: str, rows: np.ndarray | Sequence[Sequence[float]]) -> Float64MultiArray:
    fields = topic(topic_name).fields
    data = np.asarray(rows, dtype=float)
    if data.ndim == 1:
        data = data.reshape(1, -1)
    if data.shape[1] != len(fields):
        raise MessageError(f"{topic_name}: {data.shape[1]} columns, the contract has "
                           f"{len(fields)} ({', '.join(fields)})")
    msg = Float64MultiArray()
    n, k = data.shape
    msg.layout.dim = [MultiArrayDimension(label="rows", size=n, stride=n * k),
                      MultiArrayDimension(label=",".join(fields), size=k, stride=k)]
    msg.layout.data_offset = 0
    msg.data = data.ravel().tolist()
    return msg


def table_from_msg(topic_name: str, msg: Float64MultiArray, *,
                   allow_non_finite: Sequence[str] = ()) -> np.ndarray:
    """The rows of a table message as an (n, k) array, validated against the contract."""
    fields = topic(topic_name).fields
    dims = list(msg.layout.dim)
    if len(dims) != 2 or dims[0].label != "rows" or dims[1].label != ",".join(fields):
        labels = [d.label for d in dims]
        raise MessageError(f"{topic_name}: layout labels {labels} are not allowed: expected "
                           f"['rows', {','.join(fields)!r}]")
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


class RowCodec:
    """Fast one-row tables for the 100 Hz topics (state, command): a prebuilt layout, plain
    floats, the same checks as `table_from_msg`."""

    def __init__(self, topic_name: str, allow_non_finite: Sequence[str] = ()) -> None:
        self.topic_name = topic_name
        self.fields = topic(topic_name).fields
        self._label = ",".join(self.fields)
        self._k = len(self.fields)
        self._check = [i for i, f in enumerate(self.fields) if f not in allow_non_finite]
        self._dims = [MultiArrayDimension(label="rows", size=1, stride=self._k),
                      MultiArrayDimension(label=self._label, size=self._k, stride=self._k)]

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
        if (len(dims) != 2 or dims[1].label != self._label or dims[0].size != 1
                or dims[1].size != self._k or len(data) != self._k or msg.layout.data_offset):
            if len(dims) == 2 and dims[0].size > 1:
                raise MessageError(f"{self.topic_name}: {dims[0].size} rows are not allowed: "
                                   "expected one")
            return table_from_msg(self.topic_name, msg)[0].tolist()  # its precise message
        row = data.tolist()
        for i in self._check:
            x = row[i]
            if x - x != 0.0:  # NaN or infinite
                raise MessageError(f"{self.topic_name}: {self.fields[i]} = {x} is not allowed: "
                                   "expected a finite number")
        return row


def record(topic_name: str, row: np.ndarray) -> dict[str, float]:
    return dict(zip(topic(topic_name).fields, (float(x) for x in row)))


def json_msg(payload: dict[str, Any]) -> String:
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v
    return String(data=json.dumps({k: clean(v) for k, v in payload.items()}))


def json_from_msg(topic_name: str, msg: String) -> dict[str, Any]:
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
    return value
