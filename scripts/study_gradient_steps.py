#!/usr/bin/env python3
"""What the line file's gradient steps add to the average jerk of a tracked run
(docs/CONTROL.md, "Jerk at gradient steps").

For each section, trip-time factor and delay pair asked, plans as bench_lines_tracking.py does
(RR-ABC seed 1, the graph's headroom, `plan_for_tracking`) on the line with vertical curves of
each radius asked (0: the steps as stored), tracks the plan with ATSMC+DOB and prints the
plan's and the run's average jerk and, on the stepped line, the floor the steps set: a train
whose traction force follows its command with a lag cannot follow a step of the resistance, so
every step of g |delta i| crossed while the traction is regulated (on, below its envelope)
adds at least twice that to the variation of the acceleration (it jumps at the step and comes
back), which the plan, cruising or accelerating smoothly across the step, does not have.
That floor holds for a plan that keeps its speed across the step; where the plan holds its
force instead (the comfort LP's plans may), the step adds |dr| once and is in the plan's own
jerk. The plan's train jerk (`planning.comfort.train_average_jerk_mps3`) is the variation the
train has on the plan either way, read off the plan itself, which `plan_for_tracking` budgets.

    python scripts/study_gradient_steps.py        # the runs that missed the jerk target
    python scripts/study_gradient_steps.py --radii 0 3000 --runs \\
        "ttobench:CN_Songjiazhuang_Yizhuang up 12 1.05 0.5 0.1"
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from metro_ato.io import load_train
from metro_ato.metrics import average_jerk_mps3
from metro_ato.model.tables import TrainTables
from metro_ato.planning.comfort import train_average_jerk_mps3
from metro_ato.planning.headroom import plan_for_tracking
from metro_ato.safety import compute_safety_limits
from metro_ato.sweep.scenario import interval, section_label, stop_count
from metro_ato.units import GRAVITY_MPS2

from bench_lines_tracking import LINES, PLAN_SEED, headroom_problem, track  # noqa: E402

# The ATSMC+DOB runs of BENCHMARKS.md "Tracking on every line" (2026-12-18, before the
# comfort headroom budgeted the train's variation) that missed only the jerk target
# (11 -> 12 is a training section): line, direction, section along it, factor, T_d, tau.
JERK_MISSES = (
    "ttobench:CN_Songjiazhuang_Yizhuang up 2 1.05 0.5 0.1",
    "ttobench:CN_Songjiazhuang_Yizhuang up 4 1.05 0.5 0.1",
    "ttobench:CN_Songjiazhuang_Yizhuang up 11 1.05 0.5 0.1",
    "ttobench:CN_Songjiazhuang_Yizhuang up 12 1.05 0.5 0.1",
    "ttobench:CN_Songjiazhuang_Yizhuang up 12 1.05 1.2 0.4",
    "ttobench:CN_Songjiazhuang_Yizhuang up 12 1.15 0.5 0.1",
    "ttobench:CN_Songjiazhuang_Yizhuang up 12 1.15 1.2 0.4",
    "ttobench:CH_Stadelhofen_Altstetten up 0 1.05 0.5 0.1",
    "ttobench:CH_Stadelhofen_Altstetten up 0 1.05 1.2 0.4",
    "ttobench:CH_Stadelhofen_Altstetten down 2 1.05 0.5 0.1",
    "ttobench:CH_Stadelhofen_Altstetten down 2 1.05 1.2 0.4",
    "ttobench:CH_Stadelhofen_Altstetten down 2 1.15 0.5 0.1",
    "ttobench:CH_Stadelhofen_Altstetten down 2 1.15 1.2 0.4",
)


def step_floor_mps3(result, vehicle, line, running_s: float) -> float:
    """2 g |delta i| / (1 + gamma) summed over the gradient steps the run crossed with its
    traction on and below the envelope, over the running time."""
    grades = line.gradients_permille
    tables = TrainTables(vehicle, line)
    per_permille = GRAVITY_MPS2 / 1000.0 / (1.0 + vehicle.rotary_mass_factor)
    total = 0.0
    for j, at in enumerate(grades.starts_m[1:], start=1):
        k = int(np.searchsorted(result.s_m, at))
        if not 0 < k < len(result.s_m):
            continue
        force = result.traction_n[k]
        cap = tables.max_traction_n(float(result.s_m[k]), float(result.v_mps[k]))
        if 1.0 < force < 0.99 * cap:
            total += 2.0 * per_permille * abs(grades.values[j] - grades.values[j - 1])
    return total / running_s


def study(run: str, radius_m: float) -> str:
    line_name, direction, section, factor, delay, lag = run.split()
    section, factor, delay, lag = int(section), float(factor), float(delay), float(lag)
    vehicle = load_train(dict(LINES)[line_name])
    line = interval(line_name, section, section + 1, direction).with_vertical_curves(radius_m)
    t_min = headroom_problem(vehicle, line, 1e6).track.minimum_running_time_s
    tracked = plan_for_tracking(headroom_problem(vehicle, line, round(factor * t_min, 2)),
                                "rr-abc", PLAN_SEED)
    profile = tracked.result.profile
    result = track(profile, vehicle, line, compute_safety_limits(vehicle, line), "atsmc-dob",
                   delay, lag)
    running = result.kpis.running_time_s
    plan_j = average_jerk_mps3(profile.t_s, profile.a_mps2)
    train_j = train_average_jerk_mps3(tracked.problem, profile)
    floor = step_floor_mps3(result, vehicle, line, running) if radius_m == 0.0 else 0.0
    label = section_label(direction, section, stop_count(line_name, direction))
    floor_text = f"{floor:.4f}" if radius_m == 0.0 else "-"
    return (f"| {line_name.split(':')[-1]} {label} x{factor:.2f} {delay:g}/{lag:g} | "
            f"{radius_m:g} | {tracked.result.method} | {plan_j:.4f} | {train_j:.4f} | "
            f"{result.kpis.avg_jerk_mps3:.4f} | "
            f"{result.kpis.avg_jerk_mps3 - plan_j:+.4f} | {floor_text} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", default=list(JERK_MISSES),
                    help="'line direction section factor T_d tau' (default: the jerk misses)")
    ap.add_argument("--radii", type=float, nargs="+", default=[0.0, 1000.0, 3000.0, 5000.0],
                    help="vertical curve radii [m] (0: the steps as stored)")
    args = ap.parse_args()
    print("| run | R [m] | plan | plan jerk | plan's train jerk | run jerk | added | "
          "step floor (R = 0) |")
    print("|---|---|---|---|---|---|---|---|")
    for run in args.runs:
        for radius in args.radii:
            print(study(run, radius), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
