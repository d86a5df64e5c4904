#!/usr/bin/env python3
"""Line-planning benchmarks: regenerate the line section of BENCHMARKS.md.

    .venv/bin/python scripts/bench_line.py            # both directions, 4/8/15 % (~15 min)
    .venv/bin/python scripts/bench_line.py --quick    # up, 8 % only
    .venv/bin/python scripts/bench_line.py --graph    # the service through the node graph

On ttobench:CN_Songjiazhuang_Yizhuang (13 sections) with ttobench:CN_Beijing_Subway, 30 s dwell:
energy of the optimal, proportional and uniform allocations (each leg planned at its
allocated time with the exact method and certified there), CPU of a whole-line plan, of a
re-allocation after a delay and of a re-plan from a mid-section state, a 20 s late departure
from the journey's stop 4 at 8 %, the re-simulation of every planned profile (metro_ato.sim),
and the bundled journeys. Writes BENCHMARKS.md between <!-- line:begin --> and
<!-- line:end --> and docs/figures/journey_up_8.png.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from metro_ato.io import load_line, load_train
from metro_ato.io.journey import load_journey
from metro_ato.journey.allocation import RULES
from metro_ato.journey.legs import forget_kept, leg_problem
from metro_ato.journey.planner import (CurveSettings, certify, journey_curves, leg_point,
                                       passing_report, plan_journey)
from metro_ato.journey.replan import TrainState, reallocate, replan
from metro_ato.journey.timetable import plain_journey
from metro_ato.journey.verify import verify_plan
from metro_ato.errors import InfeasibleError
from metro_ato.planning import PlanningProblem
from metro_ato.planning import plan as plan_section
from metro_ato.safety import compute_safety_limits
from benchmarks_md import write_section  # noqa: E402  (scripts/ is on sys.path)

ROOT = Path(__file__).resolve().parents[1]
TRACK = "ttobench:CN_Songjiazhuang_Yizhuang"
TRAIN = "ttobench:CN_Beijing_Subway"
SUPPLEMENTS = (0.04, 0.08, 0.15)
LATE_STOP, LATE_S = 4, 20.0
NO_CERTIFY = CurveSettings(certify=False)


def say(text: str = "") -> None:
    print(text, flush=True)


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return out + ["| " + " | ".join(r) + " |" for r in rows]


def certified(plan) -> tuple[object, float]:
    """The plan with each leg certified at its allocated time, and the CPU that took."""
    start = time.process_time()
    legs = tuple(replace(leg, lower_bound_j=certify(
        leg_problem(plan.template, plan.journey, leg.leg), leg.point, leg.allocated_time_s))
        for leg in plan.legs)
    return replace(plan, legs=legs), time.process_time() - start


def plan_config(track, template, direction, supplement, checks):
    """The journey planned under every rule; the curves' CPU counts the timetable and the
    sections' safety limits and problems from empty caches (a cold start)."""
    forget_kept()
    c0 = time.process_time()
    journey = plain_journey(track, template, None, None, direction, 30.0, supplement)
    curves = journey_curves(journey, template, NO_CERTIFY)
    cpu_curves = time.process_time() - c0
    plans, cpu = {}, {}
    for rule in RULES:
        c0 = time.process_time()
        plan = plan_journey(journey, template, rule, NO_CERTIFY, curves)
        cpu_plan = time.process_time() - c0
        plans[rule], cpu_cert = certified(plan)
        cpu[rule] = (cpu_plan, cpu_cert)
        checks.extend(verify_plan(plans[rule]))
    return journey, curves, plans, cpu_curves, cpu


def energy_rows(results) -> tuple[list[list[str]], list[str]]:
    rows, notes = [], []
    for (direction, supplement), (_, _, plans, cpu_curves, cpu) in results.items():
        opt = plans["optimal"]
        gap = 100 * (opt.energy_j / opt.lower_bound_j - 1)
        row = [direction, f"{100 * supplement:g} %", f"{opt.energy_j / 1e6:.2f}",
               f"{opt.lower_bound_j / 1e6:.2f}", f"{gap:.3f} %"]
        for rule in ("proportional", "uniform"):
            p = plans[rule]
            saving = 100 * (1 - opt.energy_j / p.energy_j)
            certain = 100 * (1 - opt.energy_j / p.lower_bound_j)
            row += [f"{p.energy_j / 1e6:.2f} ({100 * (p.energy_j / p.lower_bound_j - 1):.2f} %)",
                    f"{saving:+.2f} % ({certain:+.2f} %)"]
        total = cpu_curves + sum(cpu["optimal"])
        row += [f"{cpu_curves:.1f} + {cpu['optimal'][0]:.1f} + {cpu['optimal'][1]:.1f} = "
                f"{total:.1f}"]
        rows.append(row)
        early = opt.journey.stops[-1].arrival.latest_s - opt.legs[-1].arrival_s
        notes.append(f"{direction} {100 * supplement:g} %: journey {opt.journey_time_s:.2f} s "
                     f"of {opt.journey.stops[-1].arrival.latest_s:.2f} s (last plan "
                     f"{early:.2f} s short), optimal legs at a curve vertex: "
                     f"{sum(leg.point in c.points for leg, c in zip(opt.legs, opt.curves))}"
                     f"/{len(opt.legs)}")
    return rows, notes


def replan_study(plan, checks) -> dict:
    """CPU of re-allocations after departure delays and of mid-section re-plans."""
    realloc, mid, mismatch, missed = [], [], [], 0
    for k, leg in enumerate(plan.legs[:-1]):
        for delay in (5.0, 20.0, 60.0):
            state = TrainState(leg.departure_s + delay, leg.start_m, 0.0)
            c0 = time.process_time()
            alloc, _, _ = reallocate(plan, state)
            realloc.append(time.process_time() - c0)
            missed += bool(alloc.misses)
    limit = compute_safety_limits(plan.template.vehicle, plan.journey.line).safety
    refused = []
    for leg in plan.legs:
        p = leg.profile
        for fraction, dv, dt in ((0.3, -2.0, 3.0), (0.6, 1.0, -2.0)):
            k = int(fraction * (len(p.s_m) - 1))
            position = leg.start_m + float(p.s_m[k])
            cap = min(float(limit.at(np.array([position]))[0]) - 0.1,   # under its limit
                      plan.template.vehicle.max_speed_mps - 0.01)       # and top speed
            state = TrainState(leg.departure_s + p.t_s[k] + dt, position,
                               min(max(float(p.v_mps[k]) + dv, 0.5), cap))
            c0 = time.process_time()
            try:
                r = replan(plan, state)
            except InfeasibleError as exc:   # e.g. too fast to brake for the stop ahead
                refused.append(str(exc))
                continue
            mid.append(time.process_time() - c0)
            mismatch.append(abs(float(r.profile.v_mps[0]) - state.speed_mps))
    return {"realloc": np.array(realloc), "mid": np.array(mid), "mismatch": np.array(mismatch),
            "realloc_missed": missed, "refused": refused}


def late_departure(plan) -> dict:
    """A LATE_S late departure from the journey's stop LATE_STOP: re-planned or not."""
    leg = plan.legs[LATE_STOP]
    state = TrainState(leg.departure_s + LATE_S, leg.start_m, 0.0)
    c0 = time.process_time()
    r = replan(plan, state)
    cpu = time.process_time() - c0
    energy = r.energy_j
    for i, t in enumerate(r.allocation.running_time_s[1:], start=LATE_STOP + 1):
        lp = plan.legs[i]
        point = leg_point(leg_problem(plan.template, plan.journey, lp.leg), plan.curves[i], t,
                          plan.settings, i, 9)
        energy += point.energy_j
    end = plan.journey.stops[-1].arrival.latest_s
    kept = sum(lp.energy_j for lp in plan.legs[LATE_STOP:])
    slack = sum(lp.allocated_time_s - lp.min_time_s for lp in plan.legs[LATE_STOP:])
    return {"stop": f"journey stop {LATE_STOP} ({plan.journey.stops[LATE_STOP].name})",
            "cpu": cpu, "energy": energy,
            "kept": kept, "slack": slack, "late": r.allocation.arrival_s[-1] - end,
            "late_kept": plan.legs[-1].arrival_s + LATE_S - end,
            "misses": [m.describe() for m in r.misses]}


def journeys_study(template, checks) -> list[list[str]]:
    rows = []
    for jid in ("CN_Songjiazhuang_Yizhuang_Journey_01", "CN_Songjiazhuang_Yizhuang_Journey_02"):
        journey = load_journey(jid, min_dwell_s=30.0)
        c0 = time.process_time()
        plan = plan_journey(journey, replace(template, line=journey.section_lines[0]))
        cpu = time.process_time() - c0
        prop = plan_journey(journey, plan.template, "proportional", plan.settings, None)
        checks.extend(verify_plan(plan))
        passing = passing_report(plan)
        rows.append([jid, journey.direction, f"{plan.energy_j / 1e6:.2f}",
                     f"{100 * (plan.energy_j / plan.lower_bound_j - 1):.3f} %",
                     f"{prop.energy_j / 1e6:.2f} ({len(prop.allocation.misses)} missed)",
                     "all met" if not plan.allocation.misses else "missed",
                     ", ".join(f"{p['position_m']:.0f} m at {p['time_s']:.1f} s "
                               f"{p['speed_mps'] * 3.6:.0f} km/h "
                               f"({'met' if p['meets'] else 'missed'})" for p in passing) or "-",
                     f"{cpu:.1f}"])
    return rows


def density_study(track, template) -> list[str]:
    """The optimal allocation with the default curves (one sweep of 16 multipliers per section
    and one adaptive round, DP paths) against 8 and 32 multipliers, no adaptive round, and
    samples polished to their times (one per CURVE_SPREAD time); and the DP's default 60
    levels against 120."""
    journey = plain_journey(track, template, None, None, "up", 30.0, 0.08)
    runs = {}
    sweep = NO_CERTIFY.curve_options
    for name, settings in (("default", NO_CERTIFY),
                           ("8 multipliers", replace(NO_CERTIFY, curve_options={
                               **sweep, "batch": 8})),
                           ("32 multipliers", replace(NO_CERTIFY, curve_options={
                               **sweep, "batch": 32})),
                           ("no adaptive round", replace(NO_CERTIFY, adaptive_rounds=0)),
                           ("samples polished", replace(
                               NO_CERTIFY, curve_options=dict(NO_CERTIFY.plan_options)))):
        forget_kept()
        c0 = time.process_time()
        runs[name] = (plan_journey(journey, template, "optimal", settings).energy_j,
                      time.process_time() - c0)
    base = runs["default"][0]
    out = ["Curve samples (up, 8 %; the default was chosen on this case): " + ", ".join(
        f"{name} {e / 1e6:.3f} MJ ({100 * (e / base - 1):+.3f} %, {cpu:.1f} s CPU)"
        for name, (e, cpu) in runs.items()) + "."]
    energy = {60: 0.0, 120: 0.0}
    cpu = {60: 0.0, 120: 0.0}
    for line in journey.section_lines:
        problem = replace(template, line=line)
        trip = 1.08 * problem.track.minimum_running_time_s
        for levels in energy:
            c0 = time.process_time()
            energy[levels] += plan_section(replace(problem, trip_time_s=trip), "optimal",
                                           certify=False, levels=levels).energy_j
            cpu[levels] += time.process_time() - c0
    out.append(f"DP levels (13 sections at 1.08 T_min): 60 levels {energy[60] / 1e6:.3f} MJ in "
               f"{cpu[60]:.1f} s CPU, 120 levels {energy[120] / 1e6:.3f} MJ "
               f"({100 * (energy[120] / energy[60] - 1):+.4f} %) in {cpu[120]:.1f} s.")
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--graph" in argv:   # the line service through the node graph (bench_line_graph.py)
        from bench_line_graph import main as graph_main
        return graph_main([a for a in argv if a != "--graph"])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="up, 8 %% only")
    parser.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    args = parser.parse_args(argv)
    started = time.perf_counter()
    track, train = load_line(TRACK), load_train(TRAIN)
    template = PlanningProblem(train, track.interval(0, 1), 1.0)
    configs = [("up", 0.08)] if args.quick else [(d, s) for d in ("up", "down")
                                                  for s in SUPPLEMENTS]
    checks: list = []
    results: dict = {}
    for direction, supplement in configs:
        results[(direction, supplement)] = plan_config(track, template, direction, supplement,
                                                       checks)
        opt = results[(direction, supplement)][2]["optimal"]
        say(f"{direction} {100 * supplement:g} %: optimal {opt.energy_j / 1e6:.3f} MJ, bound "
            f"{opt.lower_bound_j / 1e6:.3f} MJ")
    rows, notes = energy_rows(results)
    studies = {d: replan_study(results[(d, 0.08)][2]["optimal"], checks)
               for d in ("up", "down") if (d, 0.08) in results}
    late = {d: late_departure(results[(d, 0.08)][2]["optimal"]) for d in studies}
    journey_rows = journeys_study(template, checks)
    density = [] if args.quick else density_study(track, template)
    from metro_ato.viz.journey_plot import plot_journey
    plot_journey(results[("up", 0.08)][2], "optimal", str(ROOT / "docs/figures/journey_up_8.png"))

    cmd = "`.venv/bin/python scripts/bench_line.py" + (" --quick`" if args.quick else "`")
    md = [f"## Line planning ({time.strftime('%Y-%m-%d')}, {cmd})", "",
          f"{TRACK} (13 sections, 22.7 km) with {TRAIN}, 30 s dwell, plain timetable (first "
          "departure at 0, terminus arrival at the total time). Every leg is planned with the "
          "exact method at its allocated time and certified there (planning.bound at the "
          "allocated time: no profile meeting that time uses less). Savings are measured "
          "energies; in brackets the saving over the baseline's certified bound, i.e. what it "
          "could not beat even with a perfect solver at its times.", ""]
    md += table(["dir", "supplement", "optimal [MJ]", "sum of bounds [MJ]", "gap",
                 "proportional [MJ] (gap)", "saving vs proportional", "uniform [MJ] (gap)",
                 "saving vs uniform", "CPU curves + plan + certify [s]"], rows)
    md += [""] + [f"- {n}" for n in notes]
    md += [""] + [f"- {d}" for d in density] if density else []
    md += ["", "### Re-planning (optimal plans at 8 %)", ""]
    rows = []
    for d, st in studies.items():
        rows.append([d, f"{np.median(st['realloc']) * 1e3:.1f} / {st['realloc'].max() * 1e3:.1f}",
                     f"{np.median(st['mid']):.2f} / {st['mid'].max():.2f}",
                     f"{np.median(st['mismatch']):.2f} / {st['mismatch'].max():.2f}"])
    md += table(["dir", "re-allocation CPU median / max [ms] (36 delays)",
                 "mid-section re-plan CPU median / max [s] (26 states, less refused)",
                 "|v_plan - v| at the state median / max [m/s]"], rows)
    md += [""] + [f"- {d}: {len(st['refused'])} of the 26 states refused: " + "; ".join(
        st["refused"][:2]) for d, st in studies.items() if st["refused"]]
    md += [""]
    for d, lt in late.items():
        md += [f"- {d}: {LATE_S:g} s late from {lt['stop']} (slack left {lt['slack']:.1f} s): "
               f"re-planned arrives {lt['late']:+.2f} s against the timetable using "
               f"{lt['energy'] / 1e6:.2f} MJ to the terminus (re-plan {lt['cpu']:.2f} s CPU); "
               f"not re-planned arrives {lt['late_kept']:+.2f} s using {lt['kept'] / 1e6:.2f} MJ "
               f"({100 * (lt['energy'] / lt['kept'] - 1):+.1f} % energy to keep the timetable)"
               + (f"; missed: {'; '.join(lt['misses'])}" if lt["misses"] else "")]
    md += ["", "### Bundled journeys (optimal; proportional for comparison)", ""]
    md += table(["journey", "dir", "optimal [MJ]", "gap", "proportional [MJ]", "windows",
                 "passing points", "CPU [s]"], journey_rows)
    t_err = max(abs(c.time_error) for c in checks)
    e_err = max(abs(c.energy_error) for c in checks)
    mu = max(c.worst_control_factor for c in checks)
    margin = min(c.min_safety_margin_mps for c in checks)
    above = sum(c.above_limit for c in checks)
    md += ["", f"Re-simulation (journey.verify: each cell driven from the simulated state with "
           f"the one control factor that reaches the plan's next speed, holding the speed "
           f"where the plan is at the safety limit, 0.01 s steps, the line's own gradients) of all {len(checks)} planned legs: largest |time error| "
           f"{100 * t_err:.4f} %, largest |energy error| {100 * e_err:.4f} %, largest control "
           f"factor {mu:.5f}, least safety-limit margin {margin:+.2e} m/s ({above} legs "
           "above the limit anywhere by more than the 1e-9 m/s rounding of a planned speed "
           "at the limit).", ""]
    load = os.getloadavg()[0]
    md += [f"Benchmark run time: {time.perf_counter() - started:.0f} s wall, "
           f"{time.process_time():.0f} s CPU (load average {load:.1f} at the end, "
           f"{os.cpu_count()} cores shared with other jobs)."]
    write_section("line", "\n".join(md), Path(args.out))
    say("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
