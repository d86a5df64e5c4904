"""`track`: run a tracking controller against the delayed train (Sec. 5, 6.4-6.5, Table 9)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from metro_ato.cli.common import (
    add_energy_arguments,
    add_scenario_arguments,
    load_scenario,
    non_negative_float,
    non_negative_int,
    float_in,
    percent,
    plot_file,
    positive_float,
    write_json,
)
from metro_ato.control.closed_loop import run_closed_loop
from metro_ato.control.reference import coast_reference
from metro_ato.control.registry import CONTROLLERS, make_controller
from metro_ato.errors import MetroAtoError
from metro_ato.plant.train_plant import PlantParams, TrainPlant
from metro_ato.planning.headroom import plan_for_tracking
from metro_ato.planning.problem import PlanningProblem
from metro_ato.profile import SpeedProfile
from metro_ato.safety.limits import compute_safety_limits

HELP = "track a reference profile with a controller against a delayed train (Table 9)"
PLAN_HEADROOM = (1.0, 0.9, 0.2)  # as scripts/run_ato.py --headroom (traction, braking, m/s)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `track`."""
    add_scenario_arguments(parser)
    add_energy_arguments(parser)   # --objective: of the planned reference (--trip-time)
    ref = parser.add_mutually_exclusive_group(required=True)
    ref.add_argument("--profile", metavar="PLAN.json",
                     help="reference profile JSON (arrays t_s, s_m, v_mps, a_mps2, mode)")
    ref.add_argument("--trip-time", type=positive_float, metavar="T",
                     help="plan the reference for trip time T s as the node graph does "
                          "(RR-ABC, seed 1, headroom 1, 0.9, 0.2 m/s, the traction share "
                          "at most the train's cell-consistent one) with the comfort "
                          "headroom for an average jerk of 0.04 m/s^3 where the planner "
                          "finds a plan on time with it (planning.headroom)")
    parser.add_argument("--coast-reference", action="store_true",
                        help="with --trip-time: the smoothed coast-mode reference instead")
    parser.add_argument("--controller", required=True, choices=list(CONTROLLERS))
    parser.add_argument("--delay", type=non_negative_float, default=0.5, metavar="T_d",
                        help="transport delay of the train [s] (default 0.5)")
    parser.add_argument("--lag", type=positive_float, default=0.1, metavar="TAU",
                        help="lag time constant of the train [s] (default 0.1)")
    parser.add_argument("--mass-error", type=percent, default=0.0, metavar="PCT",
                        help="true mass minus nominal, in per cent")
    parser.add_argument("--resistance-error", type=percent, default=0.0, metavar="PCT",
                        help="true Davis resistance minus nominal, in per cent")
    parser.add_argument("--rotary-mass-error", type=percent, default=0.0, metavar="PCT")
    parser.add_argument("--noise", type=float_in(0.0, 10.0), default=0.0, metavar="STD",
                        help="speed measurement noise, standard deviation [m/s]")
    parser.add_argument("--position-noise", type=float_in(0.0, 100.0), default=0.0,
                        metavar="STD", help="position measurement noise [m]")
    parser.add_argument("--disturbance", type=float_in(0.0, 10.0), default=0.0, metavar="STD",
                        help="random gust acceleration, standard deviation [m/s^2]")
    parser.add_argument("--seed", type=non_negative_int, default=0, metavar="S")
    parser.add_argument("--dt", type=float_in(0.001, 1.0), default=0.01, metavar="S",
                        help="control and plant step [s] in [0.001, 1] (default 0.01)")
    parser.add_argument("--json", required=True, metavar="OUT", help="write KPIs and series")
    parser.add_argument("--plot", metavar="OUT.png", type=plot_file,
                         help="draw the run like Figs. 19-22")


def load_profile(path: str) -> SpeedProfile:
    """A planner's JSON: the profile arrays at the top level or under "profile"."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise MetroAtoError(f"cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise MetroAtoError(f"{path}: not UTF-8 text (byte {exc.start}): expected a planner's "
                            "JSON profile") from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, a 5000-digit integer
        raise MetroAtoError(f"{path} is not valid JSON: {str(exc)[:120]}") from None
    if isinstance(data, dict) and isinstance(data.get("profile"), dict):
        data = data["profile"]
    if not isinstance(data, dict):
        raise MetroAtoError(f"{path}: expected an object with arrays t_s, s_m, v_mps, a_mps2, "
                            "mode")
    try:
        return SpeedProfile.from_arrays(data, source=path)
    except MetroAtoError as exc:
        raise MetroAtoError(f"{path}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    """Track a profile in the core closed loop and report the KPIs; 0."""
    vehicle, line = load_scenario(args)
    limits = compute_safety_limits(vehicle, line)
    if args.profile:
        profile = load_profile(args.profile)
        if abs(profile.s_m[-1] - line.length_m) > 1.0:
            raise MetroAtoError(f"{args.profile}: the profile ends at {profile.s_m[-1]:.2f} m, "
                                f"not at the stop of {line.name} ({line.length_m:.2f} m)")
    elif args.coast_reference:
        profile = coast_reference(vehicle, line, args.trip_time, limit=limits.safety)
    else:
        profile = plan_for_tracking(PlanningProblem(
            vehicle, line, args.trip_time, traction_share=PLAN_HEADROOM[0],
            braking_share=PLAN_HEADROOM[1], speed_margin_mps=PLAN_HEADROOM[2],
            objective=args.objective), "rr-abc", seed=1).result.profile
    params = PlantParams(delay_s=args.delay, lag_s=args.lag, dt_s=args.dt,
                         mass_error_pct=args.mass_error,
                         resistance_error_pct=args.resistance_error,
                         rotary_mass_error_pct=args.rotary_mass_error,
                         speed_noise_std_mps=args.noise,
                         position_noise_std_m=args.position_noise,
                         disturbance_std_mps2=args.disturbance)
    plant = TrainPlant(vehicle, line, params, np.random.default_rng(args.seed), limits=limits)
    controller = make_controller(args.controller, args.delay, args.lag, args.dt,
                                 envelope=plant.nominal_tables)
    result = run_closed_loop(profile, controller, plant, limit=limits.safety)
    summary = result.summary()
    print(f"controller  {result.controller} on {line.name}, T_d {args.delay:g} s, "
          f"tau {args.lag:g} s")
    print(f"reference   {profile.meta.get('method', 'profile')}, "
          f"{profile.running_time_s:.2f} s, {result.reference_energy_kJ:.0f} kJ")
    print(f"arrival     {summary['arrival_time_error_s']:+.2f} s (T_D - T_R), "
          f"stop error {summary['stop_error_m']:+.3f} m, "
          f"{'stopped' if result.stopped else 'NOT stopped'}")
    print(f"energy      {summary['energy_kJ']:.0f} kJ ({summary['energy_excess_pct']:+.2f} % "
          "vs reference)")
    print(f"electric    drawn {summary['electrical_drawn_kJ']:.0f} kJ, regenerated "
          f"{summary['regenerated_kJ']:.0f} kJ, auxiliary {summary['auxiliary_kJ']:.0f} kJ, "
          f"net {summary['net_electrical_kJ']:.0f} kJ")
    print(f"speed error {summary['avg_speed_error_mps']:.4f} m/s average, "
          f"{summary['max_speed_error_mps']:.3f} m/s max")
    print(f"jerk        {summary['avg_jerk_mps3']:.4f} m/s^3 average, "
          f"{summary['p95_jerk_mps3']:.3f} m/s^3 p95; safety margin "
          f"{summary['min_safety_margin_mps']:.2f} m/s")
    print(f"ATP         {summary['atp_interventions']} emergency brake intervention(s)")
    write_json(args.json, dict(summary, line=line.name, train=vehicle.name,
                               delay_s=args.delay, lag_s=args.lag, dt_s=args.dt,
                               mass_error_pct=args.mass_error,
                               resistance_error_pct=args.resistance_error,
                               noise_std_mps=args.noise, seed=args.seed,
                               reference=dict(profile.meta),
                               t_s=result.t_s, s_m=result.s_m, v_mps=result.v_mps,
                               v_ref_mps=result.v_ref_mps, s_ref_m=result.s_ref_m,
                               atp_events=[e._asdict() for e in result.atp_events],
                               a_mps2=result.a_mps2, a_cmd_mps2=result.a_cmd_mps2))
    print(f"wrote       {args.json}")
    if args.plot:
        from metro_ato.viz.track_plot import plot_tracking
        plot_tracking([result], args.plot, title=f"{result.controller}, T_d {args.delay:g} s, "
                      f"tau {args.lag:g} s")
        print(f"wrote       {args.plot}")
    return 0 if result.stopped else 1
