"""`line`: describe an interval, its safety limits and its minimum running time (Sec. 4.1)."""
from __future__ import annotations

import argparse

import numpy as np

from metro_ato.cli.common import add_scenario_arguments, load_scenario, plot_file, write_json
from metro_ato.safety.limits import compute_safety_limits
from metro_ato.sim.flat_out import speed_ceiling
from metro_ato.units import mps_to_kmh

HELP = "print an interval, its speed limits and its minimum running time"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `line`."""
    add_scenario_arguments(parser)
    parser.add_argument("--json", metavar="OUT", help="write the figures and limits as JSON")
    parser.add_argument("--plot", metavar="OUT.png", type=plot_file,
                         help="draw the limits like Fig. 9")


def run(args: argparse.Namespace) -> int:
    """Describe the interval and its limits; 0."""
    vehicle, line = load_scenario(args)
    limits = compute_safety_limits(vehicle, line)
    fastest_line = speed_ceiling(vehicle, line)
    fastest_safe = speed_ceiling(vehicle, line, limits.safety)
    g = line.gradients_permille
    sections = [(s, e, v) for s, e, v in zip(
        line.speed_limits_mps.starts_m, list(line.speed_limits_mps.starts_m[1:]) + [line.length_m],
        line.speed_limits_mps.values)]
    print(f"line      {line.name}")
    print(f"length    {line.length_m:.1f} m, climb {line.climb_m:+.2f} m, gradients "
          f"{min(g.values):+.2f}..{max(g.values):+.2f} per mille in {len(g.values)} sections")
    print("limits    " + ", ".join(f"{s:.0f}-{e:.0f} m: {mps_to_kmh(v):.0f} km/h"
                                   for s, e, v in sections))
    length = f"{vehicle.length_m:g} m" if vehicle.length_m else "unknown length (no buffers)"
    print(f"train     {vehicle.name}: {vehicle.mass_kg / 1e3:.1f} t, gamma "
          f"{vehicle.rotary_mass_factor:g}, {length}, top {mps_to_kmh(vehicle.max_speed_mps):.0f}"
          " km/h")
    print(f"min time  {fastest_safe.running_time_s:.2f} s under the safety limit, "
          f"{fastest_line.running_time_s:.2f} s under the line limits alone")
    if args.json:
        write_json(args.json, {
            "line": line.name, "train": vehicle.name,
            "length_m": line.length_m, "climb_m": line.climb_m,
            "min_running_time_s": fastest_safe.running_time_s,
            "min_running_time_line_limit_s": fastest_line.running_time_s,
            "speed_limit_sections": [{"from_m": s, "to_m": e, "v_mps": v}
                                     for s, e, v in sections],
            "safety_limit": {"s_m": limits.safety.s_m, "v_mps": limits.safety.v_mps},
            "ebi": {"s_m": limits.ebi.s_m, "v_mps": limits.ebi.v_mps},
            "fixed_limit": {"s_m": limits.fixed.s_m, "v_mps": limits.fixed.v_mps},
            "fastest_run": {"s_m": fastest_safe.s_m[::10], "v_mps": fastest_safe.v_mps[::10]},
            "emergency_brake": {
                "deceleration_mps2": vehicle.emergency_brake.deceleration_mps2,
                "traction_cutoff_s": vehicle.emergency_brake.traction_cutoff_s,
                "brake_build_up_s": vehicle.emergency_brake.brake_build_up_s},
        })
        print(f"wrote     {args.json}")
    if args.plot:
        from metro_ato.viz.line_plot import plot_line_limits
        plot_line_limits(line, limits, args.plot, fastest_safe)
        print(f"wrote     {args.plot}")
    return 0 if np.isfinite(fastest_safe.running_time_s) else 1
