"""The data bundled with the package, by name: `qingdao`, `ttobench:<id>`.

`--line` and `--train` take a bundled name or a path. Bundled TTOBench files keep their
LICENSE (BSD-2-Clause) beside them in `metro_ato/data/ttobench/`.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from metro_ato.errors import DataFileError
from metro_ato.names import did_you_mean

DATA_DIR = Path(str(resources.files("metro_ato") / "data"))
TTOBENCH_DIR = DATA_DIR / "ttobench"
TTOBENCH_PREFIX = "ttobench:"
_FILE_SUFFIXES = (".yaml", ".yml", ".json")


def _ttobench(kind: str) -> dict[str, Path]:
    return {TTOBENCH_PREFIX + p.stem: p for p in sorted((TTOBENCH_DIR / kind).glob("*.json"))}


def bundled_lines() -> dict[str, Path]:
    """{name: file} of every bundled line (the Qingdao interval first)."""
    return {"qingdao": DATA_DIR / "qingdao_l6_line.yaml", **_ttobench("tracks")}


def bundled_trains() -> dict[str, Path]:
    """{name: file} of every bundled train (the Qingdao train first)."""
    return {"qingdao": DATA_DIR / "qingdao_l6_train.yaml", **_ttobench("trains")}


class UnknownDataName(DataFileError):
    """A --line/--train that is neither a bundled name nor an existing file."""

    def __init__(self, what: str, spec: str, known: list[str]) -> None:
        super().__init__(spec, "<name>", spec, f"a bundled {what} or a file")
        Exception.__init__(self, f"--{what} {spec!r}: no bundled {what} of that name"
                           f"{did_you_mean(spec, known)} and no such file; bundled: "
                           f"{', '.join(known)} (`python -m metro_ato data` lists them), "
                           "or give the path of a .yaml/.json file")


def _looks_like_name(spec: str) -> bool:
    return (spec.startswith(TTOBENCH_PREFIX) or
            ("/" not in spec and "\\" not in spec and not spec.lower().endswith(_FILE_SUFFIXES)))


def _resolve(spec: str, bundled: dict[str, Path], what: str) -> str:
    if spec in bundled:
        return str(bundled[spec])
    if Path(spec).is_file() or not _looks_like_name(spec):
        return spec
    # a bare id of a bundled TTOBench file is accepted too: 'CN_Beijing_Subway'
    if TTOBENCH_PREFIX + spec in bundled:
        return str(bundled[TTOBENCH_PREFIX + spec])
    raise UnknownDataName(what, spec, list(bundled))


def resolve_line(spec: str | None) -> str:
    """The file of a line given by bundled name or path (None or '': the Qingdao interval)."""
    return _resolve(spec or "qingdao", bundled_lines(), "line")


def resolve_train(spec: str | None) -> str:
    """The file of a train given by bundled name or path (None or '': the Qingdao train)."""
    return _resolve(spec or "qingdao", bundled_trains(), "train")
