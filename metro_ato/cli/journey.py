"""`journey`: plan a whole line under a timetable, with the running time allocated over the
sections for the least energy (or proportionally, or uniformly)."""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from metro_ato.cli.common import (
    add_energy_arguments,
    add_line_train_arguments,
    apply_energy_arguments,
    non_negative_int,
    plot_file,
    write_json,
)
from metro_ato.errors import MetroAtoError
from metro_ato.io import load_line, load_train
from metro_ato.io.journey import load_journey
from metro_ato.journey.allocation import RULES
from metro_ato.journey.model import DIRECTIONS
from metro_ato.journey.planner import CurveSettings, journey_curves, passing_report, plan_journey
from metro_ato.journey.timetable import plain_journey
from metro_ato.names import one_of
from metro_ato.planning import METHODS, PlanningProblem

HELP = "plan a whole line under a timetable (energy-optimal running-time allocation)"


def _supplement(text: str) -> float:
    """'8' or '8%' -> 0.08."""
    raw = text.strip()
    raw = raw[:-1].strip() if raw.endswith("%") else raw
    try:
        value = float(raw)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a percentage (e.g. 8 or 8%)") from None
    if not (math.isfinite(value) and 0.0 <= value <= 200.0):
        raise argparse.ArgumentTypeError(f"{text} is not allowed: expected a supplement in "
                                         "[0, 200] %")
    return value / 100.0


def _dwell(text: str) -> float | list[float]:
    """'30' or '30,45,30' (one per intermediate stop) [s]."""
    values = []
    for part in text.split(","):
        try:
            value = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part!r} is not a number of seconds") from None
        if not (math.isfinite(value) and 0.0 <= value <= 3600.0):
            raise argparse.ArgumentTypeError(f"{part} is not allowed: expected a dwell in "
                                             "[0, 3600] s")
        values.append(value)
    return values[0] if len(values) == 1 else values


def _journey_time(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(value) and 0.0 < value <= 86400.0):
        raise argparse.ArgumentTypeError(f"{text} is not allowed: expected a journey time in "
                                         "(0, 86400] s")
    return value


def _method(text: str) -> str:
    if text in METHODS:
        return text
    raise argparse.ArgumentTypeError(f"unknown method {text!r}: choose {one_of(text, METHODS)}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m metro_ato journey`."""
    add_line_train_arguments(parser, line_default="the journey's track, else qingdao")
    add_energy_arguments(parser)   # --objective: of the curves and the allocation
    parser.add_argument("--journey", metavar="ID|FILE",
                        help="a TTOBench journey file (or the id of a bundled one): its timing "
                        "points give the stops and windows")
    parser.add_argument("--from-stop", type=non_negative_int, metavar="I",
                        help="first stop (track index; default: the first in the direction)")
    parser.add_argument("--to-stop", type=non_negative_int, metavar="J",
                        help="last stop (track index; default: the last in the direction)")
    parser.add_argument("--dwell", type=_dwell, default=30.0, metavar="S[,S...]",
                        help="dwell at every intermediate stop, or one per stop [s] (default "
                        "30; with --journey: the least dwell)")
    total = parser.add_mutually_exclusive_group()
    total.add_argument("--supplement", type=_supplement, metavar="P",
                       help="running time P per cent over the fastest (8 or 8%%)")
    total.add_argument("--journey-time", type=_journey_time, metavar="SECONDS",
                       help="first departure to last arrival, dwell included [s]")
    parser.add_argument("--direction", choices=DIRECTIONS,
                        help="up (default) or down the track (reversed positions, gradients)")
    parser.add_argument("--allocation", choices=RULES, default="optimal",
                        help="how the running time is spread (default optimal)")
    parser.add_argument("--method", type=_method, default="optimal", metavar="NAME",
                        help="planner of the curves and sections: " + ", ".join(METHODS)
                        + " (default optimal)")
    parser.add_argument("--seed", type=non_negative_int, default=1,
                        help="seed of the heuristic methods (default 1)")
    parser.add_argument("--speed-limit", choices=("safety", "line"), default="safety",
                        help="plan under the safety limit (default) or the fixed line limits")
    parser.add_argument("--json", metavar="OUT", required=True, help="write the plan here")
    parser.add_argument("--plot", metavar="OUT.png", type=plot_file,
                        help="time-distance diagram, speed and energy per section (plans "
                        "every allocation, to compare)")


def _check_combination(args: argparse.Namespace) -> None:
    if args.journey:
        for name in ("from_stop", "to_stop", "supplement", "journey_time"):
            if getattr(args, name) is not None:
                flag = "--" + name.replace("_", "-")
                raise MetroAtoError(f"{flag} is not allowed with --journey: the journey file's "
                                    "timing points give the stops and times")
        if isinstance(args.dwell, list):
            raise MetroAtoError("--dwell with --journey is one least dwell for every stop, not "
                                "a list")
    elif args.supplement is None and args.journey_time is None:
        raise MetroAtoError("give the total time: --supplement P (per cent over the fastest "
                            "running time) or --journey-time SECONDS, or a --journey file")


def _section_rows(plan) -> list[dict]:
    return [{"from_stop": leg.from_stop, "to_stop": leg.to_stop, "start_m": leg.start_m,
             "length_m": leg.length_m, "min_time_s": leg.min_time_s,
             "allocated_time_s": leg.allocated_time_s, "running_time_s": leg.running_time_s,
             "departure_s": leg.departure_s, "arrival_s": leg.arrival_s,
             "energy_kJ": _traction_j(leg) / 1e3, **_electrical(leg),
             "objective_kJ": leg.energy_j / 1e3, "lower_bound_kJ": leg.lower_bound_j / 1e3}
            for leg in plan.legs]


def _traction_j(leg) -> float:
    """The traction work at the wheel of a leg's plan (its point's energy is the objective's)."""
    return leg.point.result.energy_j if leg.point.result is not None else math.nan


def _electrical(leg) -> dict:
    result = leg.point.result
    if result is None or result.electrical is None:
        return {key: math.nan for key in ("electrical_drawn_kJ", "regenerated_kJ",
                                          "auxiliary_kJ", "net_electrical_kJ")}
    return result.electrical.kpis()


def _stop_rows(plan) -> list[dict]:
    rows = []
    arrivals = {leg.to_stop: leg.arrival_s for leg in plan.legs}
    departures = {leg.from_stop: leg.departure_s for leg in plan.legs}
    for stop in plan.journey.stops:
        arrival, departure = arrivals.get(stop.name), departures.get(stop.name)
        rows.append({"name": stop.name, "position_m": stop.position_m, "arrival_s": arrival,
                     "departure_s": departure,
                     "dwell_s": None if arrival is None or departure is None
                     else departure - arrival})
    return rows


def _totals(plan) -> dict:
    """Journey totals; `objective_kJ` and its bound are of the planning objective, the gap
    for "net" in per cent of the energy drawn."""
    sums = {key: sum(row[key] for row in _section_rows(plan))
            for key in ("energy_kJ", "electrical_drawn_kJ", "regenerated_kJ", "auxiliary_kJ",
                        "net_electrical_kJ")}
    net = plan.template.objective == "net"
    scale = sums["electrical_drawn_kJ"] * 1e3 if net else plan.lower_bound_j
    return {"journey_time_s": plan.journey_time_s, **sums,
            "objective_kJ": plan.energy_j / 1e3, "lower_bound_kJ": plan.lower_bound_j / 1e3,
            "gap_percent": 100.0 * (plan.energy_j - plan.lower_bound_j) / scale}


def _kj(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.0f} kJ"


def run(args: argparse.Namespace) -> int:
    """Plan (and optionally re-plan and re-simulate) a journey; the exit status."""
    _check_combination(args)
    start = time.process_time()
    vehicle = apply_energy_arguments(
        load_train(args.train, regenerative_braking=not args.no_regen), args)
    if args.journey:
        track = load_line(args.line) if args.line else None
        journey = load_journey(args.journey, track, args.direction, float(args.dwell))
    else:
        track = load_line(args.line)
        direction = args.direction or "up"
        probe = PlanningProblem(vehicle, track, 1.0, speed_limit=args.speed_limit)
        journey = plain_journey(track, probe, args.from_stop, args.to_stop, direction,
                                args.dwell, args.supplement, args.journey_time)
    template = PlanningProblem(vehicle, journey.section_lines[0], 1.0,
                               speed_limit=args.speed_limit, objective=args.objective)
    settings = CurveSettings(method=args.method, seed=args.seed)
    print(f"journey   {journey.name} ({journey.direction}), {len(journey.stops)} stops, "
          f"{journey.line.length_m:.0f} m line, train {vehicle.name}", flush=True)
    curves = journey_curves(journey, template, settings)
    plans = {args.allocation: plan_journey(journey, template, args.allocation, settings, curves)}
    if args.plot:
        for rule in RULES:
            if rule not in plans:
                plans[rule] = plan_journey(journey, template, rule, settings, curves)
    plan = plans[args.allocation]
    cpu = time.process_time() - start
    arrays = plan.arrays()
    payload = {
        "journey": journey.name, "line": journey.line.name, "train": vehicle.name,
        "direction": journey.direction, "allocation": args.allocation, "method": args.method,
        "objective": args.objective, "receptivity": vehicle.electrical.receptivity,
        "speed_limit": args.speed_limit, **_totals(plan),
        "sections": _section_rows(plan), "stops": _stop_rows(plan),
        "missed_windows": [m.describe() for m in plan.allocation.misses],
        "passing_points": passing_report(plan), "notes": list(plan.notes),
        "comparison": {rule: {**_totals(p), "section_energy_kJ": [leg.energy_j / 1e3
                                                                   for leg in p.legs]}
                       for rule, p in plans.items()},
        "cpu_s": cpu,
        "profile": {k: np.asarray(v) for k, v in arrays.items()},
    }
    write_json(args.json, payload)
    for row in _section_rows(plan):
        print(f"  {row['from_stop']:>14} -> {row['to_stop']:<14} {row['length_m']:6.0f} m  "
              f"min {row['min_time_s']:6.1f} s  allocated {row['allocated_time_s']:6.1f} s  "
              f"{row['objective_kJ']:9.0f} kJ (bound {_kj(row['lower_bound_kJ'])})")
    for rule, p in plans.items():
        print(f"{rule:<13} {p.energy_j / 1e3:10.0f} kJ {args.objective}, bound "
              f"{_kj(p.lower_bound_j / 1e3)}, journey {p.journey_time_s:.1f} s")
    for note in plan.notes:
        print(f"note      {note}")
    print(f"cpu       {cpu:.1f} s")
    print(f"wrote     {args.json}")
    if args.plot:
        from metro_ato.viz.journey_plot import plot_journey
        plot_journey(plans, args.allocation, args.plot)
        print(f"wrote     {args.plot}")
    return 0
