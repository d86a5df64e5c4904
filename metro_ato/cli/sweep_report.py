"""`sweep-report`: summary tables (median, p95, worst per group) and plots of a sweep folder,
finished or still running (docs/SWEEPS.md)."""
from __future__ import annotations

import argparse
from pathlib import Path

HELP = "summarise a sweep folder: tables per group (median, p95, worst) and plots"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m metro_ato sweep-report`."""
    parser.add_argument("dir", metavar="DIR", help="the --out folder of `sweep`")
    parser.add_argument("--by", metavar="FIELD[,FIELD...]",
                        help="group by these fields together (default: each field the grid "
                        "and the cases vary, one at a time)")
    parser.add_argument("--report-dir", metavar="OUT",
                        help="write summary.md and the plots here (default DIR/report)")
    parser.add_argument("--quiet", action="store_true", help="do not print the tables")


def run(args: argparse.Namespace) -> int:
    """Tables and plots of a sweep's results; the exit status."""
    from metro_ato.sweep.report import write_report  # noqa: PLC0415 (matplotlib)

    by = [f.strip() for f in args.by.split(",") if f.strip()] if args.by else None
    text, files = write_report(Path(args.dir), by=by,
                               report_dir=Path(args.report_dir) if args.report_dir else None)
    if not args.quiet:
        print(text)
    for path in files:
        print(f"wrote {path}")
    return 0
