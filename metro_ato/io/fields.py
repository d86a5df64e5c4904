"""Strict reading of parsed YAML/JSON documents with messages naming file, field and value."""
from __future__ import annotations

import math
from typing import Any, Callable, Iterable

from metro_ato.errors import DataFileError

MISSING = object()
# The longest line a file may describe: the safety limits are computed on a 1 m grid (100 km
# took 7 s here, 1000 km 88 s), so an absurd length would hang the line data server.
MAX_LINE_LENGTH_M = 200_000.0
# A top speed beyond any train (720 km/h): the plant's tables are built on a speed grid up to
# it (1e6 m/s took 15 s, 1e300 raised numpy's "Maximum allowed size exceeded").
MAX_TOP_SPEED_MPS = 200.0
# A train lighter than a tonne is a unit mistake (its safety limit came out as 0 m/s).
MIN_TRAIN_MASS_KG = 1000.0


def check_train_size(error, speed_key: str, speed_raw: Any, top_mps: float, mass_key: str,
                     mass_raw: Any, mass_kg: float) -> None:
    """The plausibility bounds above; `error(key, raw, allowed)` builds the DataFileError."""
    if top_mps > MAX_TOP_SPEED_MPS:
        raise error(speed_key, speed_raw, f"a top speed of at most {MAX_TOP_SPEED_MPS:g} m/s "
                    f"({MAX_TOP_SPEED_MPS * 3.6:g} km/h)")
    if mass_kg < MIN_TRAIN_MASS_KG:
        raise error(mass_key, mass_raw, f"a mass of at least {MIN_TRAIN_MASS_KG:g} kg")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class Fields:
    """A mapping inside a document at `prefix` (for messages: 'speed_limits[2].from')."""

    def __init__(self, path: str, data: Any, prefix: str = "") -> None:
        self.path, self.prefix = path, prefix
        if not isinstance(data, dict):
            raise DataFileError(path, prefix or "<document>", _show(data), "a mapping of fields")
        self.data = data

    def name(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, value: Any, allowed: str) -> DataFileError:
        return DataFileError(self.path, self.name(key), value, allowed)

    def only(self, allowed: Iterable[str]) -> None:
        allowed = set(allowed)
        for key in self.data:
            if key not in allowed:
                raise self.error(str(key), "<unknown field>",
                                 "one of the known fields: " + ", ".join(sorted(allowed)))

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def raw(self, key: str, default: Any = MISSING) -> Any:
        if key not in self.data or self.data[key] is None:
            if default is MISSING:
                raise self.error(key, "<missing>", "a value (the field is required)")
            return default
        return self.data[key]

    def sub(self, key: str) -> "Fields":
        return Fields(self.path, self.raw(key), self.name(key))

    def string(self, key: str, default: Any = MISSING) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, _show(value), "a non-empty string")
        return value

    def number(self, key: str, default: Any = MISSING, *, low: float | None = None,
               high: float | None = None, strict_low: bool = False) -> float:
        value = self.raw(key, default)
        return check_number(self.path, self.name(key), value, low=low, high=high,
                            strict_low=strict_low)

    def items(self, key: str, default: Any = MISSING) -> list[Any]:
        value = self.raw(key, default)
        if not isinstance(value, list):
            raise self.error(key, _show(value), "a list")
        return value

    def choice(self, key: str, allowed: Iterable[str], default: Any = MISSING) -> str:
        allowed = list(allowed)
        value = self.raw(key, default)
        if value not in allowed:
            raise self.error(key, _show(value), "one of " + ", ".join(repr(a) for a in allowed))
        return value


def check_number(path: str, field: str, value: Any, *, low: float | None = None,
                 high: float | None = None, strict_low: bool = False) -> float:
    """A finite number within [low, high] (or (low, high] when strict_low)."""
    if isinstance(value, str) and value.strip().lower() in ("nan", "inf", "-inf", "infinity"):
        value = float(value)
    if not _is_number(value):
        allowed = "a number"
        if isinstance(value, str):
            try:
                float(value)
                allowed += " (YAML reads 1e5 as text: write 1.0e+5)"
            except ValueError:
                pass
        raise DataFileError(path, field, _show(value), allowed)
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        raise DataFileError(path, field, _show(value), "a finite number") from None
    if not math.isfinite(value):
        raise DataFileError(path, field, value, "a finite number (not NaN or infinite)")
    if low is not None and (value <= low if strict_low else value < low):
        raise DataFileError(path, field, value, f"a number {'>' if strict_low else '>='} {low:g}")
    if high is not None and value > high:
        raise DataFileError(path, field, value, f"a number <= {high:g}")
    return value


def _show(value: Any) -> Any:
    """The value itself, or a short description when its repr is long."""
    text = repr(value)
    if len(text) <= 80:
        return value
    if isinstance(value, int):
        return f"<an integer of {len(text)} digits>"
    if isinstance(value, str):
        return f"<a string of {len(value)} characters: {value[:40]!r}...>"
    size = f" of {len(value)} items" if hasattr(value, "__len__") else ""
    return f"<{type(value).__name__}{size}>"


def unit_table(doc: Fields, key: str, columns: dict[str, dict[str, float]],
               cell: Callable[[str, Any, float, str], Any], entries: str = "numbers",
               note: str = "") -> list[list[Any]]:
    """The rows of a TTOBench {"units": {column: unit}, "values": [[...], ...]} table under
    `key`: each column's unit one of `columns[column]` {unit: factor to SI}, each value
    through `cell(field name, value, factor, column)`; `entries` and `note` say in an error
    what a row lists."""
    q = doc.sub(key)
    q.only(("units", "values"))
    unit_doc = q.sub("units")
    unit_doc.only(columns)
    factors = [columns[c][unit_doc.choice(c, columns[c])] for c in columns]
    rows = []
    for i, raw in enumerate(q.items("values")):
        name = q.name(f"values[{i}]")
        if not isinstance(raw, list) or len(raw) != len(columns):
            raise DataFileError(doc.path, name, raw, f"a list of {len(columns)} {entries} "
                                f"({', '.join(columns)}){note}")
        rows.append([cell(f"{name}[{j}]", value, factor, column)
                     for j, (value, factor, column) in enumerate(zip(raw, factors, columns))])
    return rows

