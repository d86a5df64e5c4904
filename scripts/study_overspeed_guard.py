"""The overspeed guard against controllers asked to overspeed (control/overspeed.py).

Closed loops on the Qingdao interval (the 153 s coast reference) and on Yizhuang 2 -> 3 (the
graph's plan, Beijing Subway), the reference scaled up in speed by a random factor (the
controller is asked to run above the safety limit), random T_d and tau, all four
controllers, with and without the guard. Plant sets: nominal; the true train off the
nominal one (mass +-10 %, resistance +-20 %); that plus speed noise (0.02 m/s) and a delay
up to 20 % off the nominal; the noise alone; the delay alone. Prints, per set and guard:
runs, runs the ATP braked, runs above the safety limit (and the largest excess), runs the
guard acted in.

    python scripts/study_overspeed_guard.py [--runs 60] [--seed 2026] [--no-write]

writes the section "overspeed-guard" of BENCHMARKS.md.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from datetime import date
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchmarks_md import write_section  # noqa: E402

from metro_ato.control import make_controller, run_closed_loop  # noqa: E402
from metro_ato.control.reference import coast_reference  # noqa: E402
from metro_ato.io import load_interval, load_train  # noqa: E402
from metro_ato.plant import PlantParams, TrainPlant  # noqa: E402
from metro_ato.planning.api import plan  # noqa: E402
from metro_ato.planning.problem import PlanningProblem  # noqa: E402
from metro_ato.profile import SpeedProfile  # noqa: E402
from metro_ato.safety.limits import section_limits  # noqa: E402

CONTROLLERS = ("atsmc-dob", "atsmc", "stsmc", "pid")
SETS = ("nominal", "model error", "model error, noise, delay off", "noise only",
        "delay off only")


def scenarios():
    """(label, vehicle, line, limits, profile) of the two sections."""
    vehicle, line = load_train(), load_interval()
    limits = section_limits(vehicle, line)
    yield "qingdao", vehicle, line, limits, coast_reference(vehicle, line, 153.0,
                                                            limit=limits.safety)
    vehicle = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 2, 3)
    limits = section_limits(vehicle, line)
    problem = PlanningProblem(vehicle, line, 149.0, braking_share=0.9, speed_margin_mps=0.2)
    yield "yizhuang 2->3", vehicle, line, limits, plan(
        problem, "rr-abc", rng=np.random.default_rng(1)).profile


def scaled(profile: SpeedProfile, factor: float) -> SpeedProfile:
    return SpeedProfile(profile.t_s / factor, profile.s_m, profile.v_mps * factor,
                        profile.a_mps2 * factor * factor, profile.mode, dict(profile.meta))


def one_run(vehicle, line, limits, profile, kind: str, rng: np.random.Generator,
            guard: bool, draw: dict) -> dict:
    delay, lag, name, factor = draw["delay"], draw["lag"], draw["name"], draw["factor"]
    params = {"delay_s": delay, "lag_s": lag}
    if kind in SETS[1:3]:
        params.update(mass_error_pct=draw["mass"], resistance_error_pct=draw["resistance"])
    if kind in (SETS[2], SETS[3]):
        params.update(speed_noise_std_mps=0.02)
    if kind in (SETS[2], SETS[4]):
        params.update(delay_s=delay * draw["delay_off"])
    plant = TrainPlant(vehicle, line, PlantParams(**params), rng, limits=limits)
    ctrl = make_controller(name, delay, lag, envelope=plant.nominal_tables)
    result = run_closed_loop(scaled(profile, factor), ctrl, plant, max_overrun_s=20.0,
                             limit=limits.safety, guard=guard)
    s = result.summary()
    return {"atp": s["atp_interventions"] > 0, "excess": -s["min_safety_margin_mps"],
            "guarded": s["guarded_steps"] > 0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=60, help="runs per section and plant set")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--no-write", action="store_true", help="do not touch BENCHMARKS.md")
    args = ap.parse_args()
    wall = time.time()
    rows = []
    for label, vehicle, line, limits, profile in scenarios():
        for kind in SETS:
            draws_rng = np.random.default_rng(args.seed)
            draws: list[dict[str, Any]] = [{"factor": draws_rng.uniform(1.0, 1.3),
                      "delay": float(draws_rng.choice([0.0, 0.5, 0.8, 1.2, 1.5])),
                      "lag": draws_rng.uniform(0.05, 0.5),
                      "name": CONTROLLERS[i % len(CONTROLLERS)],
                      "mass": draws_rng.uniform(-10.0, 10.0),
                      "resistance": draws_rng.uniform(-20.0, 20.0),
                      "delay_off": draws_rng.uniform(0.8, 1.2),
                      "seed": int(draws_rng.integers(0, 2**31))} for i in range(args.runs)]
            for guard in (False, True):
                out = [one_run(vehicle, line, limits, profile, kind,
                               np.random.default_rng(d["seed"]), guard, d) for d in draws]
                above = [r["excess"] for r in out if r["excess"] > 0.0]
                rows.append((label, kind, "on" if guard else "off", len(out),
                             sum(r["atp"] for r in out), len(above),
                             max(above) if above else 0.0, sum(r["guarded"] for r in out)))
                print(f"{label}, {kind}, guard {rows[-1][2]}: done", file=sys.stderr,
                      flush=True)
    text = [f"## Overspeed guard against controllers asked to overspeed "
            f"({date.today().isoformat()})", "",
            f"`python scripts/study_overspeed_guard.py --runs {args.runs} --seed {args.seed}`; "
            f"{time.time() - wall:.0f} s wall, load average {os.getloadavg()[0]:.1f} at the "
            "end. Closed loops on the Qingdao interval (coast reference, 153 s) and on "
            "CN_Songjiazhuang_Yizhuang 2 -> 3 (the graph's RR-ABC plan, 149 s, Beijing "
            "Subway), the reference scaled 1.0-1.3 in speed (the controller is asked to run "
            "over the safety limit), T_d from {0, 0.5, 0.8, 1.2, 1.5} s, tau 0.05-0.5 s, the "
            "four controllers in turn; the same draws with and without the guard "
            "(control/overspeed.py). Plants: nominal; the true train off the nominal one "
            "(mass +-10 %, resistance +-20 %); that with speed noise 0.02 m/s and the "
            "delay 0.8-1.2 x the nominal; the noise alone; the delay alone. \"above the "
            "safety limit\": runs whose speed exceeded the warning limit W anywhere.", "",
            "| section | plant | guard | runs | ATP braked | above the safety limit | "
            "largest excess [m/s] | guard acted |", "|---|---|---|---|---|---|---|---|"]
    text += [f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]} | {r[5]} | {r[6]:.3f} | {r[7]} |"
             for r in rows]
    print("\n".join(text))
    if not args.no_write:
        write_section("overspeed-guard", "\n".join(text))


if __name__ == "__main__":
    main()
