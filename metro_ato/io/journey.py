"""TTOBench journey JSON (format in data/ttobench/journeys/README.md) to a `Journey`.

`timing points` is a {"units": {...}, "values": [[position, lower time, upper time, lower
speed, upper speed], ...]} table; null leaves a bound unset. Units are checked and converted
to SI here. This project adds one optional metadata field, `direction` ("up" or "down"): a
journey down the track gives its positions on the reversed track (metres from the far end).
Bundled journeys (metro_ato/data/journeys/) load by id; any other argument is a file path.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from metro_ato.errors import DataFileError, ParameterError
from metro_ato.io.catalog import DATA_DIR, TTOBENCH_PREFIX
from metro_ato.io.fields import Fields, check_number, unit_table
from metro_ato.io.loading import _read, load_line
from metro_ato.journey.model import DIRECTIONS, Journey, TimingPoint, journey_from_points
from metro_ato.model.line import Line
from metro_ato.names import did_you_mean

JOURNEY_DIR = DATA_DIR / "journeys"
COLUMNS = ("position", "lower time constraint", "upper time constraint",
           "lower speed constraint", "upper speed constraint")
_UNITS = {"position": {"m": 1.0, "km": 1000.0},
          "lower time constraint": {"s": 1.0, "min": 60.0},
          "upper time constraint": {"s": 1.0, "min": 60.0},
          "lower speed constraint": {"km/h": 1 / 3.6, "m/s": 1.0},
          "upper speed constraint": {"km/h": 1 / 3.6, "m/s": 1.0}}
METADATA = ("id", "associated track", "library version", "description", "created by",
            "license", "direction")


def bundled_journeys() -> dict[str, Path]:
    """{id: file} of the journeys bundled with the package."""
    return {p.stem: p for p in sorted(JOURNEY_DIR.glob("*.json"))}


def resolve_journey(spec: str) -> str:
    """The file of a journey given by bundled id or path."""
    bundled = bundled_journeys()
    if spec in bundled:
        return str(bundled[spec])
    if Path(spec).is_file() or "/" in spec or spec.lower().endswith(".json"):
        return spec
    raise DataFileError(spec, "<name>", spec, f"a bundled journey{did_you_mean(spec, bundled)} "
                        f"({', '.join(bundled) or 'none'}) or a journey JSON file")


def _rows(doc: Fields) -> list[TimingPoint]:
    def cell(name: str, value: Any, factor: float, column: str) -> float | None:
        if value is None and column == COLUMNS[0]:
            raise DataFileError(doc.path, name, None, "a position (it cannot be null)")
        return None if value is None else check_number(doc.path, name, value) * factor
    rows = unit_table(doc, "timing points", _UNITS, cell, entries="entries",
                      note=", null for an unset bound")
    return [TimingPoint(*row) for row in rows]


def journey_from_document(path: str, data: Any, track: Line | None = None,
                          direction: str | None = None, min_dwell_s: float = 0.0) -> Journey:
    """The journey of a parsed document on `track` (default: the bundled TTOBench track its
    metadata names), run in `direction` (default: the file's, else up)."""
    doc = Fields(path, data)
    doc.only(("metadata", "timing points"))
    meta = doc.sub("metadata")
    meta.only(METADATA)
    journey_id = meta.string("id")
    track_id = meta.string("associated track")
    meta.string("library version")
    if not journey_id.startswith(track_id + "_"):
        raise meta.error("id", journey_id, f"an id starting with the associated track "
                         f"'{track_id}_' (TTOBench rule)")
    stated = meta.choice("direction", DIRECTIONS, "up") if meta.has("direction") else None
    if direction is not None and stated is not None and direction != stated:
        raise meta.error("direction", stated, f"the direction asked for ({direction!r}), or "
                         "leave --direction out")
    direction = direction or stated or "up"
    if track is None:
        track = load_line(TTOBENCH_PREFIX + track_id)
    elif track.name != track_id:
        raise meta.error("associated track", track_id, f"the track given, {track.name!r} "
                         "(this journey belongs to another track)")
    line = track.reversed() if direction == "down" else track
    points = _rows(doc)
    try:
        return journey_from_points(journey_id, line, points, direction, min_dwell_s,
                                   field="timing points.values")
    except ParameterError as exc:
        raise DataFileError(path, exc.field, exc.value, exc.allowed) from None


def load_journey(spec: str, track: Line | None = None, direction: str | None = None,
                 min_dwell_s: float = 0.0) -> Journey:
    """A journey by bundled id or from a TTOBench journey JSON file (see the module doc)."""
    path = resolve_journey(spec)
    kind, data = _read(path)
    if kind != "json":
        raise DataFileError(path, "<file name>", Path(path).suffix, "a .json TTOBench journey")
    return journey_from_document(path, data, track, direction, min_dwell_s)
