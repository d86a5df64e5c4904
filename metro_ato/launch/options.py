"""Command-line options of `scripts/run_ato.py`, validated into a `Scenario`."""
from __future__ import annotations

import argparse
import os
import re
import sys

from metro_ato.cli.common import float_in, int_in, non_negative_int, percent
from metro_ato.errors import MetroAtoError
from metro_ato.io.catalog import resolve_line, resolve_train
from metro_ato.nodes.graph import Scenario

CONTROLLERS = ("atsmc-dob", "atsmc", "stsmc", "pid")
METHODS = ("rr-abc", "abc", "ga", "cruise", "optimal")


def headroom(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(x) for x in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not (0.5 <= values[0] <= 1 and 0.5 <= values[1] <= 1
                                and 0 <= values[2] <= 5):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not allowed: expected TRACTION,BRAKING,MARGIN with shares in [0.5, 1] "
            "and a margin in [0, 5] m/s, e.g. 0.9,0.85,0.3")
    return values


# The ranges of the nodes' parameters (their descriptors): a value outside would only fail
# when the node starts, with rclpy's exception instead of a clear message.
SEED_MAX = 2**31 - 1
_NAMESPACE_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def namespace(text: str) -> str:
    """A ROS namespace: '/'-separated tokens of letters, digits and '_', none starting with a
    digit ('' = the root)."""
    tokens = text.strip("/").split("/") if text.strip("/") else []
    if text.startswith("//") or not all(_NAMESPACE_TOKEN.match(t) for t in tokens):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not allowed: expected tokens of letters, digits and '_' separated by "
            "single '/', none starting with a digit (e.g. train1 or /fleet/train_1)")
    return text


def domain_id(text: str) -> int:
    value = non_negative_int(text)
    if value > 101:
        raise argparse.ArgumentTypeError(f"{value} is not allowed: expected a ROS domain id "
                                         "in [0, 101]")
    return value


def build_parser() -> argparse.ArgumentParser:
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
    p.add_argument("--trip-time", type=float_in(1.0, 100_000.0), default=147.0, metavar="T",
                   help="planned running time [s] (default 147)")
    p.add_argument("--method", choices=METHODS, default="rr-abc")
    p.add_argument("--budget", type=int_in(1, 10_000_000), default=None, help="planner evaluations")
    p.add_argument("--speed-limit", choices=("safety", "line"), default="safety")
    p.add_argument("--headroom", type=headroom, default=(1.0, 0.9, 0.2),
                   metavar="TRACTION,BRAKING,MARGIN",
                   help="tracking headroom of the plan: shares of the traction and braking "
                   "envelopes and a margin under the speed limit [m/s] (default 1,0.9,0.2; "
                   "1,1,0 = the paper's full-envelope plan)")
    p.add_argument("--controller", choices=CONTROLLERS, default="atsmc-dob")
    p.add_argument("--delay", type=float_in(0.0, 10.0), default=0.8, metavar="T_d",
                   help="transport delay [s] (default 0.8)")
    p.add_argument("--lag", type=float_in(0.0, 10.0, low_open=True), default=0.2, metavar="tau",
                   help="actuator lag [s] (default 0.2)")
    p.add_argument("--mass-error", type=percent, default=0.0, metavar="PCT")
    p.add_argument("--resistance-error", type=percent, default=0.0, metavar="PCT")
    p.add_argument("--noise", type=float_in(0.0, 10.0), default=0.0, metavar="STD",
                   help="speed measurement noise [m/s]")
    p.add_argument("--seed", type=int_in(1, SEED_MAX), default=1)
    p.add_argument("--domain-id", type=domain_id, default=None,
                   help="ROS domain id (default: $ROS_DOMAIN_ID or 0)")
    p.add_argument("--namespace", type=namespace, default="",
                   help="namespace of the train's topics")
    p.add_argument("--out", default="out/run", help="output folder (default out/run)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT/run.mcap")
    p.add_argument("--rate", type=float_in(0.0, 1000.0), default=0.0,
                   help="0: lockstep as fast as possible (default); r: r x real time")
    p.add_argument("--processes", action="store_true", help="one process per node")
    p.add_argument("--executor", choices=("events", "single"), default="events",
                   help="executor of the one-process graph (default events: ~10x faster)")
    p.add_argument("--no-plots", action="store_true")
    return p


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


def scenario_from(args: argparse.Namespace) -> Scenario:
    if args.to_stop is not None and args.to_stop <= args.from_stop:
        raise _bad_input(f"--to-stop {args.to_stop} is not allowed: expected a stop after "
                         f"--from-stop {args.from_stop}")
    return Scenario(
        line_file=_data_file(resolve_line, args.line),
        train_file=_data_file(resolve_train, args.train),
        from_stop=args.from_stop, to_stop=-1 if args.to_stop is None else args.to_stop,
        regenerative_braking=not args.no_regen, trip_time_s=args.trip_time,
        method=args.method, budget=args.budget or 0, speed_limit=args.speed_limit,
        traction_share=args.headroom[0], braking_share=args.headroom[1],
        speed_margin_mps=args.headroom[2],
        controller=args.controller, delay_s=args.delay, lag_s=args.lag,
        mass_error_pct=args.mass_error, resistance_error_pct=args.resistance_error,
        speed_noise_std_mps=args.noise, seed=args.seed, rate=args.rate,
        namespace=("/" + args.namespace.strip("/")) if args.namespace else "")
