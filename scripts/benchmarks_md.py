"""Shared by the benchmark scripts: replace one script's section of BENCHMARKS.md.

A section is the text between `<!-- NAME:begin -->` and `<!-- NAME:end -->`; a missing
section is appended. Scripts import this module by name (their folder is on sys.path).
"""
from __future__ import annotations

from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "BENCHMARKS.md"


def write_section(name: str, text: str, path: Path = BENCHMARKS) -> None:
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{text.strip()}\n{end}"
    current = path.read_text() if path.exists() else "# Benchmarks\n"
    if begin in current and end in current:
        head, rest = current.split(begin, 1)
        updated = head + block + rest.split(end, 1)[1]
    else:
        updated = current.rstrip() + "\n\n" + block + "\n"
    path.write_text(updated)
    print(f"wrote section '{name}' of {path}")
