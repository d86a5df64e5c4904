"""Load lines and trains by bundled name or file type; the Qingdao interval is the default."""
from __future__ import annotations

from pathlib import Path

from metro_ato.errors import DataFileError, ParameterError
from metro_ato.io import project_yaml, ttobench
from metro_ato.io.catalog import bundled_lines, bundled_trains, resolve_line, resolve_train
from metro_ato.io.parsing import parse_json, parse_yaml
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle

DEFAULT_LINE = str(bundled_lines()["qingdao"])
DEFAULT_TRAIN = str(bundled_trains()["qingdao"])


def _read(path: str):
    p = Path(path)
    if not p.is_file():
        raise DataFileError(path, "<file>", "<not found>", "an existing, readable file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(path, "<file>", f"<unreadable: {exc}>", "a UTF-8 text file") from None
    suffix = p.suffix.lower()
    if suffix == ".json":
        return "json", parse_json(text, path)
    if suffix in (".yaml", ".yml"):
        return "yaml", parse_yaml(text, path)
    raise DataFileError(path, "<file name>", p.suffix or "<no extension>",
                        "a .yaml/.yml project file or a .json TTOBench file")


def load_line(spec: str | None = None) -> Line:
    """A whole line by bundled name or from a project YAML or TTOBench track JSON file."""
    path = resolve_line(spec)
    kind, data = _read(path)
    try:
        if kind == "json":
            return ttobench.track_from_document(path, data)
        return project_yaml.line_from_document(path, data)
    except ParameterError as exc:  # a model-level check (e.g. of a section table) failed
        raise DataFileError(path, exc.field, exc.value, exc.allowed) from None


def load_train(spec: str | None = None, regenerative_braking: bool = True) -> Vehicle:
    """A train by bundled name or from a project YAML or TTOBench train JSON file."""
    path = resolve_train(spec)
    kind, data = _read(path)
    try:
        if kind == "json":
            return ttobench.train_from_document(path, data, regenerative_braking)
        return project_yaml.train_from_document(path, data)
    except ParameterError as exc:  # a model-level check (e.g. an envelope) failed
        raise DataFileError(path, exc.field, exc.value, exc.allowed) from None


def load_interval(line_spec: str | None = None, from_stop: int | None = None,
                  to_stop: int | None = None) -> Line:
    """The stop-to-stop interval `from_stop` -> `to_stop` (default: first to next stop)."""
    line = load_line(line_spec)
    n = len(line.stations)
    first = 0 if from_stop is None else from_stop
    last = first + 1 if to_stop is None else to_stop
    if not (0 <= first < n) or not (0 <= last < n) or last <= first:
        raise DataFileError(resolve_line(line_spec), "stops", f"<from {first} to {last}>",
                            f"stop indices with 0 <= from < to <= {n - 1} "
                            f"(the file has {n} stops)")
    if first == 0 and last == n - 1:
        return line
    return line.interval(first, last)
