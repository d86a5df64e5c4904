"""`plan`: plan an energy-efficient speed profile for one interval (Sec. 4, Figs. 15-18)."""
from __future__ import annotations

import argparse
import sys

import numpy as np

from metro_ato.cli.common import (add_energy_arguments, add_scenario_arguments, load_scenario,
                                  plot_file, positive_float, positive_int, write_json)
from metro_ato.names import one_of
from metro_ato.planning import METHODS, PlanningProblem, plan
from metro_ato.planning.optimal import certified_gap

MAX_BUDGET = 10_000_000  # evaluations; more would run for days


def _budget(text: str) -> int:
    value = positive_int(text)
    if value > MAX_BUDGET:
        raise argparse.ArgumentTypeError(f"{value} is not allowed: expected a positive integer "
                                         f"<= {MAX_BUDGET}")
    return value


HELP = "plan a speed profile (rr-abc, abc, ga, cruise or the exact optimum)"


def _method(text: str) -> str:
    if text in METHODS:
        return text
    raise argparse.ArgumentTypeError(f"unknown method {text!r}: choose {one_of(text, METHODS)}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `plan`."""
    add_scenario_arguments(parser)
    add_energy_arguments(parser)
    parser.add_argument("--trip-time", type=positive_float, required=True, metavar="T",
                        help="planned running time T_D [s]")
    parser.add_argument("--method", type=_method, default="rr-abc", metavar="NAME",
                        help="one of " + ", ".join(METHODS) + " (default rr-abc)")
    parser.add_argument("--seed", type=positive_int, default=1,
                        help="seed of the random generator (default 1)")
    parser.add_argument("--budget", type=_budget, metavar="N",
                        help="fitness evaluations of the population methods (default 6000)")
    parser.add_argument("--speed-limit", choices=("safety", "line"), default="safety",
                        help="plan under the safety limit (default) or the fixed line limits")
    parser.add_argument("--json", metavar="OUT", required=True, help="write the profile here")
    parser.add_argument("--plot", metavar="OUT.png", type=plot_file,
                         help="speed and energy over distance")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def _progress(quiet: bool):
    if quiet:
        return None

    def show(nit: int, nfev: int, best_j: float) -> None:
        if nit == 1 or nit % 5 == 0:
            print(f"  iteration {nit:4d}  evaluations {nfev:6d}  best fitness {best_j / 1e3:12.1f}"
                  " kJ", flush=True)
    # (optimal: one line per Lagrange multiplier tried, with that profile's energy)
    return show


def run(args: argparse.Namespace) -> int:
    """Plan a profile and report it; 0."""
    vehicle, line = load_scenario(args)
    problem = PlanningProblem(vehicle, line, args.trip_time, speed_limit=args.speed_limit,
                              objective=args.objective)
    problem.check_trip_time()
    print(f"planning {line.name}, {line.length_m:.0f} m, T = {args.trip_time:g} s with "
          f"{args.method} (minimum running time {problem.track.minimum_running_time_s:.2f} s "
          f"under the {args.speed_limit} limit)", flush=True)
    result = plan(problem, args.method, rng=np.random.default_rng(args.seed),
                  budget=args.budget, callback=_progress(args.quiet))
    p = result.profile
    payload = {
        "method": result.method, "trip_time_s": args.trip_time,
        "running_time_s": result.running_time_s, "time_error_s": result.time_error_s,
        "energy_kJ": result.energy_j / 1e3, **result.electrical.kpis(),
        "objective": args.objective, "receptivity": vehicle.electrical.receptivity,
        "avg_jerk_mps3": result.avg_jerk_mps3,
        "peak_jerk_mps3": result.peak_jerk_mps3, "evaluations": result.nfev,
        "iterations": result.nit, "wall_time_s": result.wall_time_s,
        "fitness_kJ": result.fun / 1e3, "success": result.success, "message": result.message,
        "seed": args.seed, "speed_limit": args.speed_limit, "line": line.name,
        "train": vehicle.name,
        "s_m": p.s_m, "t_s": p.t_s, "v_mps": p.v_mps, "a_mps2": p.a_mps2,
        "mode": p.mode.astype(int), "traction_n": result.traction_n,
    }
    if result.lower_bound_j is not None:
        payload["lower_bound_kJ"] = result.lower_bound_j / 1e3
    if result.x is not None:
        payload["decision_vector"] = result.x
    write_json(args.json, payload)
    print(f"energy    {result.energy_j / 1e3:.1f} kJ, running time {result.running_time_s:.2f} s "
          f"(error {result.time_error_s:+.2f} s), jerk avg {result.avg_jerk_mps3:.3f} / peak "
          f"{result.peak_jerk_mps3:.2f} m/s^3")
    el = result.electrical.kpis()
    print(f"electric  drawn {el['electrical_drawn_kJ']:.1f} kJ, regenerated "
          f"{el['regenerated_kJ']:.1f} kJ, auxiliary {el['auxiliary_kJ']:.1f} kJ, net "
          f"{el['net_electrical_kJ']:.1f} kJ (receptivity {vehicle.electrical.receptivity:g})")
    if result.lower_bound_j is not None:
        value = result.electrical.net_j if problem.track.net else result.energy_j
        gap = certified_gap(problem, value, result.lower_bound_j, result.electrical)
        print(f"bound     {result.lower_bound_j / 1e3:.1f} kJ of the {args.objective} objective "
              f"(gap {100 * gap:.3f} %{' of the energy drawn' if problem.track.net else ''})")
    print(f"run       {result.nfev} evaluations, {result.wall_time_s:.2f} s; {result.message}")
    print(f"wrote     {args.json}")
    if args.plot:
        from metro_ato.viz.plan_plot import plot_plan
        plot_plan(problem, result, args.plot)
        print(f"wrote     {args.plot}")
    if not result.success:
        print("warning: " + result.message, file=sys.stderr)
    return 0
