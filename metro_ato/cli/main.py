"""Entry point of `python -m metro_ato`: one module per sub-command, registered below.

A command module exposes `HELP` (one line), `add_arguments(parser)` and `run(args) -> int`.
Errors the project raises on purpose (MetroAtoError) print one clear line and exit 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from metro_ato.errors import MetroAtoError

COMMANDS = {
    "data": "metro_ato.cli.data",
    "journey": "metro_ato.cli.journey",
    "line": "metro_ato.cli.line",
    "plan": "metro_ato.cli.plan",
    "track": "metro_ato.cli.track",
    "sweep": "metro_ato.cli.sweep",
    "sweep-report": "metro_ato.cli.sweep_report",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # exit 2 with one line, as argparse does
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every sub-command."""
    parser = _Parser(prog="python -m metro_ato", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run a sub-command; its exit status (2 on bad input, 130 on Ctrl-C)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
