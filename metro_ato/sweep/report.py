"""Summary tables and plots of a sweep folder (`python -m metro_ato sweep-report DIR`).

Each table groups the rows (by every field the grid and the cases vary, one at a time, or by
the fields given) and gives, per KPI, the median, the 95th percentile of the bad tail (the
5th for the safety margin, where low is bad) and the worst value, over the rows without an
error. Errors (stop, arrival, time) count by magnitude. The plots are drawn when the study
varies what they show: stop error over T_d x tau, speed error distributions per controller,
energy over trip time per section.
"""
from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from metro_ato.errors import MetroAtoError
from metro_ato.sweep.params import ERROR_COLUMN
from metro_ato.sweep.report_plots import draw_plots, sort_key
from metro_ato.sweep.store import STUDY, read_rows

MAX_GROUPS = 40
MAX_FAILURES_LISTED = 20

# (column, label, magnitude?, high is bad?)
TRACK_VIEW = (
    ("avg_speed_error_mps", "avg speed error [m/s]", False, True),
    ("max_speed_error_mps", "max speed error [m/s]", False, True),
    ("stop_error_m", "abs stop error [m]", True, True),
    ("arrival_time_error_s", "abs arrival error [s]", True, True),
    ("energy_excess_pct", "energy vs reference [%]", False, True),
    ("avg_jerk_mps3", "avg jerk [m/s^3]", False, True),
    ("min_safety_margin_mps", "safety margin [m/s]", False, False),
    ("atp_interventions", "ATP brakes", False, True),
)
PLAN_VIEW = (
    ("plan_energy_kJ", "energy [kJ]", False, True),
    ("plan_time_error_s", "abs time error [s]", True, True),
    ("plan_peak_jerk_mps3", "peak jerk [m/s^3]", False, True),
    ("plan_gap_pct", "gap to bound [%]", False, True),
)


class ReportError(MetroAtoError):
    """A folder that holds no sweep, or a --by field the study does not have."""


def load(out_dir: Path) -> tuple[dict[str, Any], dict[str, list]]:
    """(study record, {column: values}) of a sweep folder, finished or not."""
    record_path = out_dir / STUDY
    if not record_path.is_file():
        raise ReportError(f"{out_dir}: no {STUDY}: not a sweep folder (expected the --out "
                          "folder of `python -m metro_ato sweep`)")
    record = json.loads(record_path.read_text(encoding="utf-8"))
    table = read_rows(out_dir)
    return record, {name: table.column(name).to_pylist() for name in table.column_names}


class Section(tuple):
    """(from_stop, to_stop), shown as 'from-to', sorted by stop."""

    def __new__(cls, first: int, last: int) -> "Section":
        return super().__new__(cls, (first, last))

    def __str__(self) -> str:
        return f"{self[0]}-{self[1]}"


def _group_key(field: str) -> Callable[[dict[str, list], int], Any]:
    if field == "section":
        return lambda cols, k: Section(cols["from_stop"][k], cols["to_stop"][k])
    return lambda cols, k: cols[field][k]


def _stats(values: list, magnitude: bool, high_bad: bool) -> tuple[float, float, float] | None:
    x = np.array([v for v in values if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    if magnitude:
        x = np.abs(x)
    tail = np.percentile(x, 95 if high_bad else 5)
    return float(np.median(x)), float(tail), float(x.max() if high_bad else x.min())


def _cell(stats: tuple[float, float, float] | None) -> str:
    if stats is None:
        return "-"
    return " / ".join(_num(v) for v in stats)


def _num(v: float) -> str:
    if v == 0 or not math.isfinite(v):
        return f"{v:g}"
    digits = max(0, 3 - int(math.floor(math.log10(abs(v)))) - 1)
    return f"{v:,.{min(digits, 4)}f}"


def views(cols: dict[str, list]) -> list[tuple[str, str, bool, bool]]:
    """The KPIs of this kind of run that have at least one value."""
    out = []
    for view in TRACK_VIEW + PLAN_VIEW:
        if view[0] in cols and any(v is not None for v in cols[view[0]]):
            out.append(view)
    return out


def group_table(cols: dict[str, list], fields: Sequence[str]) -> tuple[list[str], list[list]]:
    """(header, rows): one row per combination of `fields` (all rows when empty)."""
    n = len(cols["point"])
    keys = [_group_key(f) for f in fields]
    groups: dict[tuple, list[int]] = defaultdict(list)
    for k in range(n):
        groups[tuple(key(cols, k) for key in keys)].append(k)
    kpis = views(cols)
    track = "stopped" in cols
    header = [*(fields or ["all"]), "points", "failed"] + (["not stopped"] if track else []) \
        + [label for _, label, _, _ in kpis]
    rows = []
    for group in sorted(groups, key=lambda g: tuple(map(sort_key, g))):
        index = groups[group]
        ok = [k for k in index if cols[ERROR_COLUMN][k] is None]
        row: list[Any] = list(group) if fields else ["all"]
        row += [len(index), len(index) - len(ok)]
        if track:
            row.append(sum(cols["stopped"][k] is False for k in ok))
        for column, _, magnitude, high_bad in kpis:
            row.append(_cell(_stats([cols[column][k] for k in ok], magnitude, high_bad)))
        rows.append(row)
    return header, rows


def markdown(header: list[str], rows: list[list]) -> str:
    """A markdown table of `rows` under `header`."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def groupings(record: dict[str, Any], cols: dict[str, list],
              by: Sequence[str] | None) -> list[list[str]]:
    """The groupings of the tables: `by` together, or each varied field on its own."""
    known = set(cols) | {"section"}
    if by:
        for field in by:
            if field not in known:
                raise ReportError(f"--by {field}: not a field of this study; fields: "
                                  + ", ".join(sorted(record.get("varied", [])) or ["(none)"]))
        return [list(by)]
    out = [[]]
    for field in record.get("varied", []):
        distinct = {_group_key(field)(cols, k) for k in range(len(cols["point"]))}
        if 1 < len(distinct) <= MAX_GROUPS:
            out.append([field])
    return out


def write_report(out_dir: Path, by: Sequence[str] | None = None,
                 report_dir: Path | None = None) -> tuple[str, list[Path]]:
    """Write REPORT_DIR/summary.md and the plots; returns (markdown text, files)."""
    record, cols = load(out_dir)
    report_dir = report_dir or out_dir / "report"
    report_dir.mkdir(parents=True, exist_ok=True)
    n = len(cols.get("point", []))
    failed = [k for k in range(n) if cols[ERROR_COLUMN][k] is not None]
    parts = [f"# Sweep {record['study']} ({record['run']})", "",
             f"{n} of {record['points']} points have a row; {len(failed)} failed. Cells: "
             "median / p95 of the bad tail / worst, over the rows without an error.", ""]
    if n:
        for fields in groupings(record, cols, by):
            title = "all points" if not fields else "by " + ", ".join(fields)
            parts += [f"## {title}", "", markdown(*group_table(cols, fields)), ""]
    if failed:
        parts += ["## failed points", "", markdown(
            ["point", "error"], [[cols["point"][k], cols[ERROR_COLUMN][k]]
                                 for k in failed[:MAX_FAILURES_LISTED]]), ""]
        if len(failed) > MAX_FAILURES_LISTED:
            parts.append(f"... and {len(failed) - MAX_FAILURES_LISTED} more")
    files = draw_plots(record, cols, report_dir) if n > len(failed) else []
    if files:
        parts += ["## plots", ""] + [f"![{p.stem}]({p.name})" for p in files] + [""]
    text = "\n".join(parts)
    summary = report_dir / "summary.md"
    summary.write_text(text, encoding="utf-8")
    return text, [summary, *files]
