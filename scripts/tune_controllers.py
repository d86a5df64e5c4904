#!/usr/bin/env python3
"""Run the tuning procedure (metro_ato.control.tuning, docs/CONTROL.md) for the controllers
and print the gains for metro_ato/control/registry.py TUNED.

The training scenarios: every section of `TRAINING_SECTIONS` (in its direction) with its
natural train, planned as the node graph plans a tracked trip and as
scripts/bench_lines_tracking.py plans its evaluation sections (RR-ABC seed 1, headroom 1, 0.9,
0.2 m/s, then planning.headroom.plan_for_tracking: the traction share the trip time leaves and
the comfort headroom) for each of `TRAINING_FACTORS` times the minimum running time of that
problem. Same seed and budget for every controller; the current defaults are the first candidate.

    python scripts/tune_controllers.py                       # all four, 160 + 80 candidates
    python scripts/tune_controllers.py --controllers pid --budget 40 --refine 20 --jobs 1
"""
from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from metro_ato.control.registry import TUNED
from metro_ato.control.tuning import (
    SEARCH_SPACES,
    TRAINING_FACTORS,
    TRAINING_SECTIONS,
    TRAINING_TRAINS,
    TuningScenario,
    evaluate,
    scenario,
    tune,
)
from metro_ato.io import load_train
from metro_ato.planning.headroom import plan_for_tracking
from metro_ato.planning.problem import PlanningProblem
from metro_ato.sweep.scenario import interval, section_label, stop_count

NAMES = ("atsmc-dob", "atsmc", "stsmc", "pid")
HEADROOM = (1.0, 0.9, 0.2)  # the graph's default (metro_ato/launch/options.py --headroom)
SEED = 2020


def training_scenarios() -> list[TuningScenario]:
    """The planned training scenarios (sections x factors)."""
    out = []
    for line_name, sections in TRAINING_SECTIONS.items():
        vehicle = load_train(TRAINING_TRAINS[line_name])
        for direction, i in sections:
            line = interval(line_name, i, i + 1, direction)
            label = section_label(direction, i, stop_count(line_name, direction))
            base = PlanningProblem(vehicle, line, 1e6, traction_share=HEADROOM[0],
                                   braking_share=HEADROOM[1], speed_margin_mps=HEADROOM[2])
            t_min = base.track.minimum_running_time_s
            for factor in TRAINING_FACTORS:
                problem = PlanningProblem(vehicle, line, round(factor * t_min, 2),
                                          traction_share=HEADROOM[0],
                                          braking_share=HEADROOM[1],
                                          speed_margin_mps=HEADROOM[2])
                profile = plan_for_tracking(problem, "rr-abc", 1).result.profile
                out.append(scenario(vehicle, line, profile, f"{line_name} {label} x{factor:g}"))
    return out


def start_sample(name: str) -> dict:
    """The current defaults in the search space's names (defaults for new dimensions)."""
    defaults = {"coast_dead_zone_mps2": 0.01, "dob_filter_s": 1.5, "a_rate": 0.002,
                "shape_lag": True, "follow_line": False}
    return {k: TUNED[name].get(k, defaults.get(k)) for k in SEARCH_SPACES[name]}


def run(job: tuple) -> tuple[str, dict, float, float, float]:
    name, budget, refine = job
    scenarios = training_scenarios()
    before = evaluate(name, start_sample(name), scenarios)
    cpu = time.process_time()
    result = tune(name, scenarios, np.random.default_rng(SEED), budget=budget, refine=refine,
                  start=start_sample(name),
                  progress=lambda i, s: print(f"  {name} {i}: {s:.3f}", flush=True)
                  if i % 10 == 0 else None)
    return name, result.best, result.best_score, before, time.process_time() - cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", nargs="+", default=list(NAMES), choices=NAMES)
    ap.add_argument("--budget", type=int, default=160, help="random candidates")
    ap.add_argument("--refine", type=int, default=80, help="local search steps")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    args = ap.parse_args()
    jobs = [(name, args.budget, args.refine) for name in args.controllers]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for name, best, best_score, before, cpu in pool.map(run, jobs):
            rounded = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in best.items()}
            print(f"tuned {name}: score {best_score:.3f} (defaults {before:.3f}), "
                  f"{cpu:.0f} s CPU: {json.dumps(rounded)}", flush=True)
    print("copy these into metro_ato/control/registry.py TUNED, then rerun the benchmarks")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
