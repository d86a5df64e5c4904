"""Command-line options of `scripts/run_ato.py`, validated into a `Scenario`.

Imports no rclpy: `--help` and bad arguments answer without loading ROS. The options that set
node parameters take their type, range, choices, default and help from the parameter table
(`nodes/parameters.py`, through `launch/scenario.py`).
"""
from __future__ import annotations

import argparse
import os
import re
import sys

from metro_ato.cli.common import float_in, int_in, non_negative_float, non_negative_int
from metro_ato.errors import MetroAtoError
from metro_ato.io.catalog import resolve_line, resolve_train
from metro_ato.launch.isolation import MAX_DOMAIN_ID
from metro_ato.launch.live_view import add_foxglove_options
from metro_ato.launch.scenario import Scenario, field_parameter, field_range
from metro_ato.names import one_of

# scenario field -> (option, metavar); each takes the table's type, range and default
TABLE_OPTIONS = {
    "trip_time_s": ("--trip-time", "T"), "method": ("--method", "NAME"),
    "budget": ("--budget", "N"), "objective": ("--objective", "KIND"),
    "speed_limit": ("--speed-limit", "KIND"),
    "controller": ("--controller", "NAME"), "delay_s": ("--delay", "T_d"),
    "lag_s": ("--lag", "tau"), "mass_error_pct": ("--mass-error", "PCT"),
    "resistance_error_pct": ("--resistance-error", "PCT"),
    "speed_noise_std_mps": ("--noise", "STD"), "seed": ("--seed", "N"),
    "rate": ("--rate", "R"), "command_timeout_s": ("--command-timeout", "S"),
}
_NAMESPACE_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def choice(field: str, choices: tuple[str, ...]):
    """An argparse type: one of `choices`, with the closest suggested."""
    def check(text: str) -> str:
        if text not in choices:
            raise argparse.ArgumentTypeError(f"unknown {field.replace('_', ' ')} {text!r}: "
                                             f"choose {one_of(text, choices)}")
        return text
    return check


def table_type(field: str):
    """The argparse type of a scenario field, from the parameter table."""
    p = field_parameter(field)
    if p.choices:
        return choice(field, p.choices)
    low, high, strict = field_range(field)
    if p.type is int:
        return int_in(int(low), int(high))
    return float_in(float(low), float(high), low_open=strict)


def headroom(text: str) -> tuple[float, float, float]:
    """TRACTION,BRAKING,MARGIN within the ranges of the planner's parameters."""
    names = ("traction_share", "braking_share", "speed_margin_mps")
    ranges = [field_range(n)[:2] for n in names]
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(lo <= v <= hi for v, (lo, hi) in zip(values, ranges)):
        (t0, t1), _, (m0, m1) = ranges
        raise argparse.ArgumentTypeError(
            f"{text!r} is not allowed: expected TRACTION,BRAKING,MARGIN with shares in "
            f"[{t0:g}, {t1:g}] and a margin in [{m0:g}, {m1:g}] m/s, e.g. 0.9,0.85,0.3")
    return values


def namespace(text: str) -> str:
    """A ROS namespace: '/'-separated tokens of letters, digits and '_', none starting with a
    digit ('' = the root)."""
    tokens = text.strip("/").split("/") if text.strip("/") else []
    if text.startswith("//") or not all(_NAMESPACE_TOKEN.match(t) for t in tokens):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not allowed: expected tokens of letters, digits and '_' separated by "
            "single '/', none starting with a digit (e.g. train1 or /fleet/train_1)")
    return text


domain_id = int_in(0, MAX_DOMAIN_ID)  # a ROS domain id


def add_table_options(p: argparse.ArgumentParser, fields=tuple(TABLE_OPTIONS)) -> None:
    """Add the options that set node parameters, typed and bounded by the table."""
    for field in fields:
        flag, metavar = TABLE_OPTIONS[field]
        param = field_parameter(field)
        allowed = param.allowed()
        text = f"{param.description} ({allowed}; default {param.default})"
        p.add_argument(flag, dest=field, type=table_type(field), default=param.default,
                       metavar=metavar, help=text.replace("%", "%%"))


def build_parser() -> argparse.ArgumentParser:
    """The parser of `scripts/run_ato.py`."""
    p = argparse.ArgumentParser(
        prog="run_ato.py", description="Run the metro_ato node graph for one trip: line data "
        "server, profile planner, tracking controller, delayed train plant and recorder.")
    p.add_argument("--line", default="", metavar="NAME|FILE",
                   help="bundled line (qingdao, ttobench:<id>) or a line file (default: qingdao)")
    p.add_argument("--train", default="", metavar="NAME|FILE",
                   help="bundled train (qingdao, ttobench:<id>) or a train file (default: qingdao)")
    p.add_argument("--from-stop", type=non_negative_int, default=0, metavar="I")
    p.add_argument("--to-stop", type=non_negative_int, default=None, metavar="J")
    p.add_argument("--no-regen", action="store_true", help="TTOBench trains: no regen brake")
    p.add_argument("--receptivity", type=float_in(0.0, 1.0), default=None, metavar="R",
                   help="share of the regenerated energy the supply absorbs, in [0, 1] "
                   "(default: the train file's, else 1)")
    p.add_argument("--auxiliary-power-kw", type=non_negative_float, default=None, metavar="P",
                   help="auxiliary power (HVAC, lighting) [kW] >= 0 (default: the train "
                   "file's, else 0)")
    add_table_options(p)
    add_service_options(p)
    p.add_argument("--headroom", type=headroom, default=tuple(
        field_parameter(n).default for n in ("traction_share", "braking_share",
                                             "speed_margin_mps")),
                   metavar="TRACTION,BRAKING,MARGIN",
                   help="tracking headroom of the plan: shares of the traction and braking "
                   "envelopes and a margin under the speed limit [m/s] (default 1,0.9,0.2; "
                   "1,1,0 = the paper's full-envelope plan)")
    p.add_argument("--domain-id", type=domain_id, default=None,
                   help="ROS domain id (default: a free one, reserved for this run)")
    p.add_argument("--namespace", type=namespace, default="",
                   help="namespace of the train's topics (default: the root)")
    p.add_argument("--out", default="out/run", help="output folder (default out/run)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT/run.mcap")
    p.add_argument("--processes", action="store_true", help="one process per node")
    p.add_argument("--executor", choices=("events", "single"), default="events",
                   help="executor of the one-process graph (default events: ~10x faster)")
    p.add_argument("--no-plots", action="store_true")
    add_foxglove_options(p)
    return p


SERVICE_OPTIONS = ("dwell", "supplement", "journey", "round_trip", "trips", "layover",
                   "dwell_extension", "random_dwell_extensions", "no_replan",
                   "replan_threshold")


def share_and_max(text: str) -> tuple[float, float]:
    """SHARE:MAX_S of the random dwell extensions."""
    share, _, top = text.partition(":")
    try:
        values = (float(share), float(top))
    except ValueError:
        values = (-1.0, -1.0)
    if not (0.0 < values[0] <= 1.0 and 0.0 < values[1] <= 600.0):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: expected SHARE:MAX_S with "
                                         "a share in (0, 1] and seconds in (0, 600], e.g. "
                                         "0.1:30")
    return values


def add_service_options(p: argparse.ArgumentParser) -> None:
    """A line service: one train serving every station from --from-stop to --to-stop."""
    g = p.add_argument_group("line service", "any of these runs a line service over stops "
                             "--from-stop..--to-stop (default: the whole line) instead of one "
                             "interval")
    g.add_argument("--dwell", type=float_in(0.0, 600.0), default=None, metavar="S",
                   help="least dwell at every intermediate stop [s] (default 30)")
    g.add_argument("--supplement", type=float_in(0.0, 200.0), default=None, metavar="PCT",
                   help="running-time supplement over the fastest run [%%] (default 8)")
    g.add_argument("--journey", default=None, metavar="ID|FILE",
                   help="a TTOBench journey (bundled id or file): its stops and windows")
    g.add_argument("--return", dest="round_trip", action="store_true",
                   help="turn round at the terminus and run back down the line")
    g.add_argument("--trips", type=int_in(1, 50), default=None, metavar="N",
                   help="round trips (implies --return; default 1)")
    g.add_argument("--layover", type=float_in(0.0, 3600.0), default=None, metavar="S",
                   help="layover at a terminus [s] (default 120)")
    g.add_argument("--dwell-extension", action="append", default=None, metavar="STOP:SECONDS",
                   help="lengthen the dwell before departure STOP (0 = the first stop, over "
                   "the whole service) by SECONDS; repeatable")
    g.add_argument("--random-dwell-extensions", type=share_and_max, default=None,
                   metavar="SHARE:MAX_S", help="extend the dwell of a SHARE of the departures "
                   "by up to MAX_S, seeded by --seed (e.g. 0.1:30)")
    g.add_argument("--no-replan", action="store_true", help="never re-plan (the baseline)")
    g.add_argument("--replan-threshold", type=float_in(0.0, 600.0), default=None, metavar="S",
                   help="re-plan a departure this far off the plan [s] (default 1)")


def service_fields(args: argparse.Namespace) -> dict:
    """The Scenario fields of the line service options (service False when none is given)."""
    given = [o for o in SERVICE_OPTIONS if getattr(args, o, None) not in (None, False)]
    if not given:
        return {}
    from metro_ato.service.extensions import parse_extensions
    if args.journey and args.round_trip:
        raise _bad_input("--journey with --return is not allowed: a journey file's timing "
                         "points run one way (use --from-stop/--to-stop for a round trip)")
    extensions = ",".join(args.dwell_extension or [])
    try:
        parse_extensions(extensions, "--dwell-extension")
    except MetroAtoError as exc:
        raise _bad_input(str(exc)) from None
    share, top = args.random_dwell_extensions or (0.0, 30.0)
    fields = {"service": True, "dwell_extensions": extensions,
              "random_extension_share": share, "random_extension_max_s": top,
              "round_trip": bool(args.round_trip) or bool(args.trips),
              "replanning": not args.no_replan,
              "journey_file": _data_file(_resolve_journey, args.journey or "")}
    for option, field in (("dwell", "station_dwell_s"), ("supplement", "supplement_pct"),
                          ("trips", "trips"), ("layover", "layover_s"),
                          ("replan_threshold", "replan_threshold_s")):
        if getattr(args, option) is not None:
            fields[field] = getattr(args, option)
    return fields


def _journey_track(spec: str) -> str:
    """The bundled track a journey file names ('ttobench:<id>')."""
    from metro_ato.io.catalog import TTOBENCH_PREFIX
    from metro_ato.io.journey import load_journey
    from metro_ato.model.line import REVERSED_SUFFIX
    try:
        name = load_journey(spec).line.name
    except MetroAtoError as exc:
        raise _bad_input(str(exc)) from None
    return TTOBENCH_PREFIX + name.removesuffix(REVERSED_SUFFIX)


def _resolve_journey(spec: str) -> str:
    from metro_ato.io.journey import resolve_journey
    return resolve_journey(spec)


def _bad_input(message: str) -> SystemExit:
    """Exit 2 with one line, as argparse does."""
    print(f"error: {message}", file=sys.stderr)
    return SystemExit(2)


def _data_file(resolve, spec: str) -> str:
    """The absolute file of a bundled name or path ('' = the node's default)."""
    if not spec:
        return ""
    try:
        return os.path.abspath(resolve(spec))
    except MetroAtoError as exc:
        raise _bad_input(str(exc)) from None


def scenario_from(args: argparse.Namespace, run_id: str = "") -> Scenario:
    """The Scenario of parsed options; exit 2 on an option the parser cannot check alone."""
    if args.to_stop is not None and args.to_stop <= args.from_stop:
        raise _bad_input(f"--to-stop {args.to_stop} is not allowed: expected a stop after "
                         f"--from-stop {args.from_stop}")
    table = {field: getattr(args, field) for field in TABLE_OPTIONS}
    line = args.line
    if getattr(args, "journey", None) and not line:   # the track the journey file names
        line = _journey_track(args.journey)
    return Scenario(
        line_file=_data_file(resolve_line, line),
        train_file=_data_file(resolve_train, args.train),
        from_stop=args.from_stop, to_stop=-1 if args.to_stop is None else args.to_stop,
        regenerative_braking=not args.no_regen,
        receptivity=-1.0 if args.receptivity is None else args.receptivity,
        auxiliary_power_kw=-1.0 if args.auxiliary_power_kw is None else args.auxiliary_power_kw,
        traction_share=args.headroom[0],
        braking_share=args.headroom[1], speed_margin_mps=args.headroom[2],
        namespace=("/" + args.namespace.strip("/")) if args.namespace else "", run_id=run_id,
        **table, **service_fields(args))
