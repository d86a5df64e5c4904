#!/usr/bin/env python3
"""Tracking on every section of every bundled line: BENCHMARKS.md section
"Tracking on every line".

Every stop-to-stop section of every bundled line with its natural train, in both directions
(up: the line as its file stores it; down: the other way, `Line.reversed`, as the sweeps and
`journey --direction down` run it; sections named by the file's stop indices), planned with RR-ABC,
seed 1, the graph's tracking headroom (1, 0.9, 0.2 m/s) for 1.05, 1.15 and 1.30 times the
minimum running time of that planning problem (the fastest plan under the safety limit with
the headroom), but with the traction share the trip time leaves for tracking
(metro_ato.planning.headroom.tracking_problem: the train's cell-consistent share, as the
node graph's planner plans a single trip) and the comfort headroom where the planner stays on
time with it (planning.headroom.plan_for_tracking, as `track --trip-time` plans; the plan
without it is planned too, for its energy cost), tracked
by each controller for (T_d, tau) = (0.5, 0.1) and (1.2, 0.4) s with the ATP on. One row per line and controller: how many runs meet every
target, and the median and worst run of each index (with its section, factor and pair).
Whether a section served to tune the controllers (metro_ato.control.tuning.TRAINING_SECTIONS,
each in its direction) is reported apart: "held-out" rows are sections no tuning ever saw
(every other section and direction), per direction and over both.

    python scripts/bench_lines_tracking.py                 # everything (see BENCHMARKS.md)
    python scripts/bench_lines_tracking.py --skip-long     # without the 00_* reference tracks
    python scripts/bench_lines_tracking.py --directions down --controllers pid
    python scripts/bench_lines_tracking.py --lines ttobench:CN_Songjiazhuang_Yizhuang \\
        --controllers atsmc-dob --json out/lines.json --no-write
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from datetime import date
from pathlib import Path

import numpy as np

from metro_ato.control import ReferenceTable, make_controller, run_closed_loop
from metro_ato.control.reference import profile_energy_j
from metro_ato.control.tuning import is_training
from metro_ato.io import load_train
from metro_ato.metrics import average_jerk_mps3
from metro_ato.model.line import DIRECTIONS
from metro_ato.model.tables import TrainTables
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.planning.api import plan
from metro_ato.planning.headroom import plan_for_tracking, tracking_problem
from metro_ato.planning.problem import PlanningProblem
from metro_ato.safety.limits import section_limits
from metro_ato.sweep.scenario import interval, section_label, stop_count

from benchmarks_md import write_section  # noqa: E402  (scripts/ is on sys.path)

LINES = (
    ("qingdao", "qingdao"),
    ("ttobench:CN_Songjiazhuang_Yizhuang", "ttobench:CN_Beijing_Subway"),
    ("ttobench:CH_Stadelhofen_Altstetten", "ttobench:CH_Stadler_FLIRT_TPF"),
    ("ttobench:00_reference", "ttobench:CH_Stadler_FLIRT_TPF"),
    ("ttobench:00_var_gradient_plus_10", "ttobench:CH_Stadler_FLIRT_TPF"),
    ("ttobench:00_var_speed_limit_wind", "ttobench:CH_Stadler_FLIRT_TPF"),
)
LONG = {"ttobench:00_reference", "ttobench:00_var_gradient_plus_10",
        "ttobench:00_var_speed_limit_wind"}
FACTORS = (1.05, 1.15, 1.30)
PAIRS = ((0.5, 0.1), (1.2, 0.4))
NAMES = ("atsmc-dob", "atsmc", "stsmc", "pid")
HEADROOM = (1.0, 0.9, 0.2)  # the graph's default (metro_ato/launch/options.py --headroom)
PLAN_SEED = 1
# index -> (target, how the run's value is compared): the tracking targets (docs/CONTROL.md).
TARGETS = {"atp_interventions": 0, "avg_speed_error_mps": 0.05, "stop_error_m": 0.1,
           "arrival_time_error_s": 0.5, "energy_excess_pct": 1.0, "avg_jerk_mps3": 0.04}
SHOWN = (("avg_speed_error_mps", "speed error [m/s]", "{:.4f}", abs),
         ("stop_error_m", "stop error [m]", "{:+.3f}", abs),
         ("arrival_time_error_s", "arrival error [s]", "{:+.2f}", abs),
         ("energy_excess_pct", "energy [%]", "{:+.2f}", lambda x: x),
         ("avg_jerk_mps3", "jerk [m/s^3]", "{:.4f}", lambda x: x))


def plan_check(profile, vehicle, line, dt_s: float = 0.02) -> tuple[float, float]:
    """What exact tracking of `profile` asks of the nominal train: the speed [m/s] the plan
    gains beyond the traction and braking envelopes (integrated excess acceleration), and the
    traction work [kJ] it needs (m a + R(s, v), traction part, on the true line)."""
    ref = ReferenceTable.from_profile(profile, dt_s)
    tables = TrainTables(vehicle, line)
    m = vehicle.effective_mass_kg
    beyond = work = 0.0
    for k in range(int(ref.end_time_s / dt_s)):
        s, v, a = ref.at(k * dt_s)
        need = m * a + tables.resistance_n(s, v)
        if need > 0.0:
            work += need * v * dt_s
            beyond += max(need - tables.max_traction_n(s, v), 0.0) / m * dt_s
        else:
            beyond += max(-need - tables.max_braking_n(s, v), 0.0) / m * dt_s
    return beyond, work / 1e3


def shares(rows: list[dict]) -> list[tuple[str, str]]:
    """(train, the traction shares its plans used) for the section's text."""
    out: dict[str, set[float]] = {}
    for r in rows:
        out.setdefault(r["train"], set()).add(r["traction_share"])
    return [(n, "/".join(f"{x:g}" for x in sorted(v))) for n, v in out.items()]


def meets(row: dict) -> bool:
    return (row["atp_interventions"] == 0 and row["stopped"]
            and all(abs(row[k]) <= v for k, v in TARGETS.items() if k != "atp_interventions"))


def n_sections(line_name: str, direction: str = "up") -> int:
    return stop_count(line_name, direction) - 1


def headroom_problem(vehicle, line, trip_time_s: float) -> PlanningProblem:
    """The planning problem of `line` at `trip_time_s` with the graph's HEADROOM."""
    return PlanningProblem(vehicle, line, trip_time_s, traction_share=HEADROOM[0],
                           braking_share=HEADROOM[1], speed_margin_mps=HEADROOM[2])


def track(profile, vehicle, line, limits, name: str, delay_s: float, lag_s: float,
          guard: bool = True):
    """`profile` tracked by controller `name` against the plant with this delay and lag,
    the ATP on (`limits`: the line's safety limits), under the overspeed guard unless
    `guard` is False."""
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay_s, lag_s=lag_s), limits=limits)
    ctrl = make_controller(name, delay_s, lag_s, envelope=plant.nominal_tables)
    return run_closed_loop(profile, ctrl, plant, limit=limits.safety, guard=guard)


def run_section(job: tuple) -> list[dict]:
    """All factors, pairs and controllers on one section (one worker process); `section`
    counts along the direction of travel."""
    line_name, train_name, direction, section, factors, pairs, names, radius_m = job
    vehicle = load_train(train_name)
    line = interval(line_name, section, section + 1, direction).with_vertical_curves(radius_m)
    label = section_label(direction, section, stop_count(line_name, direction))
    limits = section_limits(vehicle, line)  # shared with the supervisor's guard
    t_min = headroom_problem(vehicle, line, 1e6).track.minimum_running_time_s
    rows = []
    for factor in factors:
        trip = round(factor * t_min, 2)
        cpu = time.process_time()
        raw = headroom_problem(vehicle, line, trip)
        tracked = plan_for_tracking(raw, "rr-abc", PLAN_SEED)
        problem, profile = tracked.problem, tracked.result.profile
        plan_cpu = time.process_time() - cpu
        # what the comfort headroom costs: the plan without it (planning.headroom)
        plain = (tracked.result if not tracked.comfortable else
                 plan(tracking_problem(raw, None), "rr-abc",
                      rng=np.random.default_rng(PLAN_SEED)))
        caps = tracked.caps
        ref_jerk = average_jerk_mps3(profile.t_s, profile.a_mps2)
        beyond, work_kJ = plan_check(profile, vehicle, line)
        planned_kJ = profile_energy_j(profile, vehicle, line) / 1e3
        for delay, lag in pairs:
            for name in names:
                cpu = time.process_time()
                summary = track(profile, vehicle, line, limits, name, delay, lag).summary()
                row = {k: summary[k] for k in (
                    "controller", "atp_interventions", "avg_speed_error_mps",
                    "max_speed_error_mps", "stop_error_m", "arrival_time_error_s",
                    "energy_excess_pct", "avg_jerk_mps3", "min_safety_margin_mps", "stopped",
                    "guarded_steps")}
                row.update(line=line_name, train=train_name, direction=direction,
                           section=section, label=label, factor=factor,
                           trip_time_s=trip, min_time_s=t_min, delay_s=delay, lag_s=lag,
                           length_m=line.length_m, reference_jerk_mps3=ref_jerk,
                           traction_share=problem.traction_share,
                           comfort_factor=caps.factor, comfort_reachable=caps.reachable,
                           comfort_least_jerk_mps3=caps.least_average_jerk_mps3,
                           comfortable=tracked.comfortable,
                           comfort_energy_pct=100.0 * (tracked.result.energy_j
                                                       / plain.energy_j - 1.0),
                           plain_plan_jerk_mps3=average_jerk_mps3(plain.profile.t_s,
                                                                  plain.profile.a_mps2),
                           plan_time_error_s=tracked.result.time_error_s,
                           plan_beyond_envelope_mps=beyond,
                           plan_exact_energy_pct=100.0 * (work_kJ / planned_kJ - 1.0),
                           plan_cpu_s=plan_cpu, run_cpu_s=time.process_time() - cpu,
                           training=is_training(line_name, direction, section))
                row["meets"] = meets(row)
                rows.append(row)
    return rows


def _where(row: dict) -> str:
    return f"{row['label']}, x{row['factor']:g}, {row['delay_s']:g}/{row['lag_s']:g}"


def _table_row(line_label: str, name: str, direction: str, group: list[dict]) -> str:
    cells = []
    for key, _, fmt, mag in SHOWN:
        values = np.array([r[key] for r in group])
        worst = max(group, key=lambda r: mag(r[key]))
        cells.append(f"{fmt.format(float(np.median(values)))} / "
                     f"{fmt.format(worst[key])} ({_where(worst)})")
    atp = sum(r["atp_interventions"] for r in group)
    guarded = sum(r.get("guarded_steps", 0) > 0 for r in group)
    met = sum(r["meets"] for r in group)
    return (f"| {line_label} | {name} | {direction} | {len(group)} | {met}/{len(group)} | "
            f"{atp} | {guarded} | " + " | ".join(cells) + " |")


def table(rows: list[dict], title: str) -> list[str]:
    """Per (line, controller): one row per direction and one over both directions (runs
    meeting every target, median and worst); then the same over every line."""
    out = [f"**{title}**", "",
           "| line | controller | direction | runs | all targets | ATP | guarded | "
           + " | ".join(f"{label} median / worst (section, factor, pair)"
                        for _, label, _, _ in SHOWN) + " |",
           "|---|---|---|---|---|---|---|" + "---|" * len(SHOWN)]
    order = [x for x, _ in LINES]
    keys = sorted({(r["line"], r["controller"]) for r in rows},
                  key=lambda k: (order.index(k[0]), NAMES.index(k[1])))
    lines_seen = len({r["line"] for r in rows})
    pooled = [(None, name) for name in NAMES if any(r["controller"] == name for r in rows)]
    for line_name, name in keys + (pooled if lines_seen > 1 else []):
        group = [r for r in rows if line_name in (None, r["line"]) and r["controller"] == name]
        label = "**all lines**" if line_name is None else line_name.replace("ttobench:", "")
        present = [d for d in DIRECTIONS if any(r["direction"] == d for r in group)]
        for direction in present:
            out.append(_table_row(label, name, direction,
                                  [r for r in group if r["direction"] == direction]))
        if len(present) > 1:
            out.append(_table_row(label, name, "both", group))
    return out + [""]


def comfort_table(rows: list[dict]) -> list[str]:
    """One row per line and set: what the comfort headroom (planning.headroom) did to the
    plans: caps applied, target out of reach, plans that fell back, the plans' own average
    jerk with and without it, and its energy cost."""
    plans = [r for r in rows if r["controller"] == rows[0]["controller"]
             and r["delay_s"] == PAIRS[0][0]]
    out = ["**The plans' comfort headroom (planning.headroom.plan_for_tracking)**", "",
           "| line | set | direction | plans | capped | out of reach | fell back | plan jerk "
           "without / with [m/s^3] worst | energy cost [%] median / worst (section, factor) |",
           "|---|---|---|---|---|---|---|---|---|"]
    keys = sorted({(r["line"], r["training"], r["direction"]) for r in plans},
                  key=lambda k: ([x for x, _ in LINES].index(k[0]), k[1],
                                 DIRECTIONS.index(k[2])))
    for line_name, training, direction in keys:
        group = [r for r in plans if r["line"] == line_name and r["training"] == training
                 and r["direction"] == direction]
        worst = max(group, key=lambda r: r["comfort_energy_pct"])
        cost = np.median([r["comfort_energy_pct"] for r in group])
        out.append(
            f"| {line_name.replace('ttobench:', '')} | {'training' if training else 'held out'}"
            f" | {direction} | {len(group)} | {sum(r['comfort_factor'] < 1.0 for r in group)} | "
            f"{sum(not r['comfort_reachable'] for r in group)} | "
            f"{sum(not r['comfortable'] for r in group)} | "
            f"{max(r['plain_plan_jerk_mps3'] for r in group):.4f} / "
            f"{max(r['reference_jerk_mps3'] for r in group):.4f} | {cost:+.2f} / "
            f"{worst['comfort_energy_pct']:+.2f} ({worst['label']}, x{worst['factor']:g}) |")
    return out + [""]


def causes(rows: list[dict], name: str = "atsmc-dob") -> list[str]:
    """Each missed target of controller `name` next to what the plan itself asks (a plan whose own
    jerk is over the target, a plan beyond the train's envelopes, a plan whose exact
    tracking costs more energy than the target allows), counted."""
    counts: dict[str, int] = {}
    for r in rows:
        if r["controller"] != name or r["meets"]:
            continue
        for k, v in TARGETS.items():
            value = r[k] if k == "atp_interventions" else abs(r[k])
            if value <= v:
                continue
            if k == "avg_jerk_mps3" and not r["comfort_reachable"]:
                why = ("jerk: no plan at this trip time meets it (2 a + b over T_D above the "
                       "target at the smallest caps the trip time allows)")
            elif k == "avg_jerk_mps3" and not r["comfortable"]:
                why = ("jerk: the planner found no plan on time with the comfort headroom "
                       "(the plan is the one without)")
            elif k == "avg_jerk_mps3" and r["reference_jerk_mps3"] > 0.95 * v:
                why = "jerk: the plan's own average jerk is >= 0.038 m/s^3"
            elif k == "avg_speed_error_mps" and r["plan_beyond_envelope_mps"] >= 0.1:
                why = "speed error: the plan asks >= 0.1 m/s beyond the train's envelopes"
            elif k == "energy_excess_pct" and r["plan_exact_energy_pct"] >= 0.8 * v:
                why = "energy: exact tracking of the plan alone costs >= +0.8 %"
            else:
                why = f"{k}: the controller's"
            counts[why] = counts.get(why, 0) + 1
    return [f"- {n} x {why}" for why, n in sorted(counts.items(), key=lambda x: -x[1])]


def failures(rows: list[dict], name: str = "atsmc-dob") -> list[str]:
    """The runs of controller `name` that miss a target, with the indices they miss."""
    out = []
    for r in rows:
        if r["controller"] != name or r["meets"]:
            continue
        missed = [k for k, v in TARGETS.items()
                  if (r[k] > v if k == "atp_interventions" else abs(r[k]) > v)]
        if not r["stopped"]:
            missed.append("not stopped")
        out.append(f"- {r['line'].replace('ttobench:', '')} section {_where(r)}: "
                   + ", ".join(f"{k} {r[k]:+.4g}" if k in r else k for k in missed)
                   + f" (plan: jerk {r['reference_jerk_mps3']:.4f}, "
                   f"{r['plan_beyond_envelope_mps']:.3f} m/s beyond the envelopes, exact "
                   f"tracking {r['plan_exact_energy_pct']:+.2f} % energy)")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", nargs="+", default=[x for x, _ in LINES],
                    choices=[x for x, _ in LINES])
    ap.add_argument("--controllers", nargs="+", default=list(NAMES), choices=NAMES)
    ap.add_argument("--sections", type=int, nargs="+",
                    help="only these section indices (along the direction of travel)")
    ap.add_argument("--directions", nargs="+", choices=DIRECTIONS, default=list(DIRECTIONS),
                    help="up: the line as stored, down: the other way (default: both)")
    ap.add_argument("--factors", type=float, nargs="+", default=list(FACTORS),
                    help="trip-time factors (default: %(default)s)")
    ap.add_argument("--skip-long", action="store_true",
                    help="leave out the long TTOBench reference tracks (00_*)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    ap.add_argument("--json", metavar="OUT", help="write every run's row")
    ap.add_argument("--no-write", action="store_true", help="do not touch BENCHMARKS.md")
    ap.add_argument("--vertical-curve-radius", type=float, default=0.0, metavar="M",
                    help="spread the file's gradient steps over vertical curves of this "
                         "radius (Line.with_vertical_curves; default 0: as stored)")
    args = ap.parse_args()
    trains = dict(LINES)
    jobs = []
    directions = [d for d in DIRECTIONS if d in args.directions]
    for line_name in args.lines:
        if args.skip_long and line_name in LONG:
            continue
        for direction in directions:
            for i in range(n_sections(line_name, direction)):
                if args.sections is None or i in args.sections:
                    jobs.append((line_name, trains[line_name], direction, i,
                                 tuple(args.factors), PAIRS, tuple(args.controllers),
                                 args.vertical_curve_radius))
    wall, cpu = time.time(), time.process_time()
    rows: list[dict] = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for result in pool.map(run_section, jobs):
            rows.extend(result)
            r = result[0]
            first = result[0]["controller"]
            ok = sum(x["meets"] for x in result if x["controller"] == first)
            n = sum(x["controller"] == first for x in result)
            print(f"{r['line']} section {r['label']} ({r['length_m']:.0f} m): {first} "
                  f"meets every target in {ok}/{n} runs", flush=True)
    wall = time.time() - wall
    worker_cpu = sum(r["plan_cpu_s"] for r in rows if r["controller"] == rows[0]["controller"]
                     and r["delay_s"] == PAIRS[0][0]) + sum(r["run_cpu_s"] for r in rows)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=1))
    held = [r for r in rows if not r["training"]]
    trained = [r for r in rows if r["training"]]
    command = "python scripts/bench_lines_tracking.py " + " ".join(sys.argv[1:])
    every = set(args.controllers) == set(NAMES)
    title = "Tracking on every line" + ("" if every else " (" + ", ".join(args.controllers) + ")")
    if args.vertical_curve_radius:
        title += f", vertical curves of {args.vertical_curve_radius:g} m"
    text = [f"## {title} ({date.today().isoformat()})", "",
            f"`{command.strip()}`; {len(rows)} closed-loop runs, {wall:.0f} s wall, "
            f"{worker_cpu:.0f} s CPU in the workers (planning and closed loops), "
            f"load average {os.getloadavg()[0]:.1f} at the end.", "",
            "Every stop-to-stop section of the bundled lines with their natural trains, run "
            + " and ".join(directions) + " (up: the line as its file stores it; down: the "
            "other way, `Line.reversed`, as the sweeps and `journey --direction down` run it; "
            "a section is named by the file's stop indices, \"down 5->4\" for the section "
            "4->5 run the other way); "
            "RR-ABC seed 1 plans with the graph's headroom (braking 0.9, 0.2 m/s) for "
            "1.05/1.15/1.30 x the minimum running time of that problem, but with the traction "
            "share the trip time leaves for tracking, as the node graph's planner and `track` "
            "plan a single trip (planning.headroom.tracking_problem: "
            + ", ".join(f"{n.replace('ttobench:', '')} {s}" for n, s in shares(rows))
            + "), and with the comfort headroom for an average jerk of 0.04 m/s^3 where the "
            "planner stays on time with it, as `track --trip-time` plans "
            "(planning.headroom.plan_for_tracking; docs/CONTROL.md, \"Comfort headroom\"); "
            "the reference energy is the plan's as the planner books it; "
            "(T_d, tau) = (0.5, 0.1) and (1.2, 0.4) s; "
            "ATP on; the supervisor's overspeed guard on (control/overspeed.py; \"guarded\": "
            "the runs in which it lowered a command). "
            "Targets: no ATP intervention, average speed error <= 0.05 m/s, |stop "
            "error| <= 0.1 m, |arrival error| <= 0.5 s, energy <= +1 % over the reference, "
            "average jerk <= 0.04 m/s^3. The worst run of each index is named by (section, "
            "trip-time factor, T_d/tau).", ""]
    text += table(held, "Held-out sections (never seen by the tuning procedure in this "
                        "direction)")
    if trained:
        text += table(trained, "Training sections (metro_ato.control.tuning."
                               "TRAINING_SECTIONS)")
    text += comfort_table(rows)
    focus = "atsmc-dob" if "atsmc-dob" in args.controllers else args.controllers[0]
    missed = failures(rows, focus)
    text += [f"{focus} runs missing a target: " + (str(len(missed)) if missed else "none")]
    if missed:
        text += ["", "Missed targets, by what the plan asks (a run can miss several):", ""]
        text += causes(rows, focus) + ["", "The runs:", ""] + missed
    print("\n".join(text))
    if not args.no_write:  # a subset of the controllers has a section of its own
        key = "lines-tracking" + ("" if every else "-" + "-".join(args.controllers))
        if args.vertical_curve_radius:
            key += f"-vertical-curves-{args.vertical_curve_radius:g}"
        write_section(key, "\n".join(text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
