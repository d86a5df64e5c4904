#!/usr/bin/env python3
"""The bridge ratio of comfort plans on the planners' tuning set (docs/PLANNING.md, "Comfort
braking"): for each tuning section, trip-time factor and seed, the comfort plan
(planning.headroom.tracking_problem with the 0.04 m/s^3 target) unbridged and at each bridge
ratio, against the plan without comfort headroom: its lateness, energy and average jerk.

    python scripts/tune_comfort_bridge.py --factors 1.07 --jobs 2
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from metro_ato.io import load_interval, load_train
from metro_ato.metrics import average_jerk_mps3
from metro_ato.planning.api import plan
from metro_ato.planning.headroom import COMFORT_JERK_MPS3, tracking_problem
from metro_ato.planning.problem import PlanningProblem

from bench_lines import TUNING_SEEDS, TUNING_SET  # noqa: E402  (scripts/ is on sys.path)
from bench_lines_tracking import HEADROOM, LINES  # noqa: E402

RATIOS = (None, 0.8, 0.7, 0.6, 0.5)


def run_case(job: tuple) -> str:
    """One tuning case: the plan without comfort headroom, then the comfort plan per ratio."""
    line_name, section, factor, seed = job
    vehicle = load_train(dict(LINES)[line_name])
    line = load_interval(line_name, section, section + 1)
    kw = dict(traction_share=HEADROOM[0], braking_share=HEADROOM[1],
              speed_margin_mps=HEADROOM[2])
    trip = round(factor * PlanningProblem(vehicle, line, 1e6, **kw)
                 .track.minimum_running_time_s, 2)
    raw = PlanningProblem(vehicle, line, trip, **kw)
    plain = plan(tracking_problem(raw, None), "rr-abc", rng=np.random.default_rng(seed))
    comfort = tracking_problem(raw, COMFORT_JERK_MPS3)
    cells = []
    for ratio in RATIOS:
        problem = replace(comfort, bridge_ratio=ratio)
        if comfort.speed_limit == "safety":
            problem = problem.under_limits(comfort.track.limits)
        r = plan(problem, "rr-abc", rng=np.random.default_rng(seed))
        cells.append(f"{r.time_error_s:+.2f} s, {100 * (r.energy_j / plain.energy_j - 1):+.1f} %"
                     f", J {average_jerk_mps3(r.profile.t_s, r.profile.a_mps2):.4f}")
    name = line_name.replace("ttobench:", "")
    return f"| {name} {section} x{factor:g} seed {seed} | " + " | ".join(cells) + " |"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--factors", type=float, nargs="+", default=[1.07])
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    jobs = [(line_name, i, f, seed) for line_name, i in TUNING_SET for f in args.factors
            for seed in TUNING_SEEDS]
    print("| case | " + " | ".join("unbridged" if r is None else f"ratio {r}" for r in RATIOS)
          + " |")
    print("|---|" + "---|" * len(RATIOS))
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for row in pool.map(run_case, jobs):
            print(row, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
