#!/usr/bin/env python3
"""Regenerate the tracking section of BENCHMARKS.md (paper Sec. 6.4-6.5).

On the planner's profiles (`metro_ato.planning.api.plan`, tracking headroom
PlanningProblem(traction_share, braking_share, speed_margin_mps) = HEADROOM, the launcher's
default): Table 8 (ATSMC+DOB for the four (T_d, tau) pairs on the RR-ABC and the exact optimal
profiles for 147 s and 153 s), the headroom study (which plan headroom the targets need),
Table 9 (all four controllers on the 153 s RR-ABC profile, every pair), robustness (mass
+-10 %, resistance +-20 %, noise, gusts), closed-loop speed, and figures like Figs. 19-23
under docs/figures/track_*.png.

    python scripts/bench_tracking.py            # full run, a few minutes
    python scripts/bench_tracking.py --quick    # two delay pairs, fewer cases

The controllers' gains come from scripts/tune_controllers.py (docs/CONTROL.md).
"""
from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import metro_ato
from metro_ato.control import ReferenceTable, make_controller, run_closed_loop
from metro_ato.control.reference import coast_reference, profile_energy_j, profile_traction_n
from metro_ato.control.tuning import TRAINING_FACTORS, TUNING_CASES
from metro_ato.io import load_interval, load_train
from metro_ato.metrics import average_jerk_mps3
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.planning.api import plan
from metro_ato.planning.problem import PlanningProblem
from metro_ato.safety import compute_safety_limits

from benchmarks_md import write_section  # noqa: E402  (scripts/ is on sys.path)

REPO = Path(__file__).resolve().parents[1]
PAIRS = ((0.5, 0.1), (0.8, 0.2), (1.0, 0.3), (1.2, 0.4))
NAMES = ("atsmc-dob", "atsmc", "stsmc", "pid")
TARGETS = {"avg_speed_error_mps": 0.05, "stop_error_m": 0.1, "arrival_time_error_s": 0.5,
           "energy_excess_pct": 1.0, "avg_jerk_mps3": 0.04, "min_safety_margin_mps": 0.0,
           "atp_interventions": 0}
HEADROOM = (1.0, 0.9, 0.2)     # traction share, braking share, speed margin [m/s]
HEADROOMS = ((1.0, 1.0, 0.0), (1.0, 0.95, 0.1), (1.0, 0.9, 0.1), (1.0, 0.95, 0.2), HEADROOM)
PLANS = ((147.0, "rr-abc"), (147.0, "optimal"), (153.0, "rr-abc"), (153.0, "optimal"))
PLAN_SEED = 1                  # the planner node's default seed
INDICES = (("arrival_time_error_s", "arrival time error [s]", "{:+.2f}", True),
           ("energy_kJ", "total traction energy [kJ]", "{:,.0f}", False),
           ("energy_excess_pct", "energy vs reference [%]", "{:+.2f}", False),
           ("avg_jerk_mps3", "average jerk [m/s^3]", "{:.4f}", False),
           ("avg_speed_error_mps", "average speed error [m/s]", "{:.4f}", False),
           ("max_speed_error_mps", "max speed error [m/s]", "{:.3f}", False),
           ("stop_error_m", "stop error [m]", "{:+.3f}", True),
           ("p95_jerk_mps3", "p95 jerk [m/s^3]", "{:.3f}", False),
           ("min_safety_margin_mps", "smallest safety margin [m/s]", "{:.2f}", None))


def planned(scenario, trip_time_s, method, headroom=HEADROOM):
    """The planner's profile as the node graph gets it (seed PLAN_SEED, default budget)."""
    vehicle, line, _ = scenario
    problem = PlanningProblem(vehicle, line, trip_time_s, traction_share=headroom[0],
                              braking_share=headroom[1], speed_margin_mps=headroom[2])
    return plan(problem, method=method, rng=np.random.default_rng(PLAN_SEED)).profile


def run(scenario, profile, name, delay, lag, seed=1, **plant_kwargs):
    vehicle, line, limits = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay, lag_s=lag, **plant_kwargs),
                       np.random.default_rng(seed), limits=limits)
    ctrl = make_controller(name, delay, lag, envelope=plant.nominal_tables)
    return run_closed_loop(profile, ctrl, plant, limit=limits.safety)


def meets(summary: dict) -> dict[str, bool]:
    out = {}
    for key, bound in TARGETS.items():
        value = summary[key]
        if key == "min_safety_margin_mps":
            out[key] = value >= bound  # under the safety limit everywhere
        elif key in ("energy_excess_pct", "atp_interventions"):
            out[key] = value <= bound
        else:
            out[key] = abs(value) <= bound
    return out


def verdict(summary: dict) -> str:
    ok = meets(summary)
    return ("all met" if all(ok.values())
            else "missed: " + ", ".join(k for k, v in ok.items() if not v))


def table8(results: dict) -> list[str]:
    lines = ["### Table 8: ATSMC+DOB under the four fixed delays, on the planner's profiles",
             "", "| profile | T_d [s] | tau [s] | avg speed error [m/s] | max speed error "
             "[m/s] | stop error [m] | arrival error [s] | energy vs ref [%] | avg jerk "
             "[m/s^3] | safety margin [m/s] | targets |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (label, d, tau), res in results.items():
        s = res.summary()
        lines.append(f"| {label} | {d:g} | {tau:g} | {s['avg_speed_error_mps']:.4f} | "
                     f"{s['max_speed_error_mps']:.3f} | {s['stop_error_m']:+.3f} | "
                     f"{s['arrival_time_error_s']:+.2f} | {s['energy_excess_pct']:+.2f} | "
                     f"{s['avg_jerk_mps3']:.4f} | {s['min_safety_margin_mps']:+.3f} | "
                     f"{verdict(s)} |")
    return lines


def headroom_table(rows: dict) -> list[str]:
    lines = ["| headroom (traction, braking, speed margin) | 147 s min. running time [s] | "
             "worst avg speed error [m/s] | worst abs stop error [m] | worst abs arrival "
             "error [s] | worst energy vs ref [%] | smallest safety margin [m/s] | ATP "
             "interventions | targets at all four pairs |", "|---|---|---|---|---|---|---|---|---|"]
    for hr, (minimum, results) in rows.items():
        s = [r.summary() for r in results]
        ok = all(all(meets(x).values()) for x in s)
        lines.append(
            f"| {hr[0]:g}, {hr[1]:g}, {hr[2]:g} m/s | {minimum:.2f} | "
            f"{max(x['avg_speed_error_mps'] for x in s):.4f} | "
            f"{max(abs(x['stop_error_m']) for x in s):.3f} | "
            f"{max(abs(x['arrival_time_error_s']) for x in s):.2f} | "
            f"{max(x['energy_excess_pct'] for x in s):+.2f} | "
            f"{min(x['min_safety_margin_mps'] for x in s):+.3f} | "
            f"{sum(x['atp_interventions'] for x in s)} | {'yes' if ok else 'no'} |")
    return lines


def table9(results: dict, ref_energy_kj: float) -> tuple[list[str], list[str]]:
    lines, misses = [], []
    for (d, tau), res in results.items():
        lines += ["", f"#### T_d = {d:g} s, tau = {tau:g} s (reference {ref_energy_kj:,.0f} kJ)",
                  "", "| index | " + " | ".join(NAMES) + " |", "|---|" + "---|" * len(NAMES)]
        for key, label, fmt, absolute in INDICES:
            vals = {n: res[n].summary()[key] for n in NAMES}
            if absolute is None:
                best = max(vals, key=lambda n: vals[n])
            else:
                best = min(vals, key=lambda n: abs(vals[n]) if absolute else vals[n])
            cells = [("**" + fmt.format(vals[n]) + "**") if n == best else fmt.format(vals[n])
                     for n in NAMES]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
            if key in ("arrival_time_error_s", "energy_kJ", "avg_jerk_mps3",
                       "avg_speed_error_mps", "stop_error_m") and best != "atsmc-dob":
                score = (lambda n: abs(vals[n])) if absolute else (lambda n: vals[n])
                if score(best) < score("atsmc-dob") - 1e-12:
                    misses.append(f"T_d {d:g}/tau {tau:g}: {label}: {best} "
                                  f"{fmt.format(vals[best])} vs ATSMC+DOB "
                                  f"{fmt.format(vals['atsmc-dob'])}")
    return lines, misses


def speed_rows(scenario, profile, repeats: int) -> list[dict]:
    """Best-of-`repeats` closed-loop speed of each controller on this process's core build."""
    vehicle, line, _ = scenario
    rows = []
    for name in NAMES:
        plant = TrainPlant(vehicle, line, PlantParams(delay_s=1.0, lag_s=0.3, dt_s=0.01),
                           limits=scenario[2])  # the ATP supervises every step
        ctrl = make_controller(name, 1.0, 0.3, envelope=plant.nominal_tables)
        ref = ReferenceTable.from_profile(profile, 0.01)
        wall = cpu = np.inf
        for _ in range(repeats):
            w0, c0 = time.perf_counter(), time.process_time()
            res = run_closed_loop(profile, ctrl, plant, reference=ref)
            wall = min(wall, time.perf_counter() - w0)
            cpu = min(cpu, time.process_time() - c0)
        rows.append({"controller": name, "build": metro_ato.BUILD, "wall_s": wall, "cpu_s": cpu,
                     "steps": len(res.t_s) + int(round(1.0 / 0.01)),
                     "sim_s": res.kpis.running_time_s})
    return rows


def pure_python_speed_rows(profile, repeats: int) -> list[dict]:
    """speed_rows in a child process with METRO_ATO_PURE_PYTHON=1 (the interpreted core)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "profile.pkl"
        path.write_bytes(pickle.dumps(profile))
        env = dict(os.environ, METRO_ATO_PURE_PYTHON="1")
        out = subprocess.run([sys.executable, __file__, "--speed-json", str(path),
                              "--repeats", str(repeats)], env=env, capture_output=True,
                             text=True, check=True)
    return json.loads(out.stdout)


def speed(scenario, profile, repeats: int) -> list[str]:
    lines = ["Best of the repeats; CPU = process time (the machine's 2 cores are shared); "
             "the pure-Python rows run in a child process with METRO_ATO_PURE_PYTHON=1.", "",
             "| controller | core | wall x real time | CPU x real time | per step (CPU) [us] |",
             "|---|---|---|---|---|"]
    rows = speed_rows(scenario, profile, repeats) + pure_python_speed_rows(profile, repeats)
    for r in rows:
        lines.append(f"| {r['controller']} | {r['build']} | {r['sim_s'] / r['wall_s']:.0f}x | "
                     f"{r['sim_s'] / r['cpu_s']:.0f}x | {r['cpu_s'] / r['steps'] * 1e6:.1f} |")
    return lines


def figures(results: dict, robust: dict, fig_dir: Path, reference_work) -> list[str]:
    from metro_ato.viz.track_plot import plot_tracking
    written = []
    pairs = list(results)
    for i in range(0, len(pairs), 2):
        for (d, tau) in pairs[i:i + 2]:
            path = fig_dir / f"track_fig19_20_delay_{d:g}_{tau:g}.png"
            plot_tracking([results[(d, tau)]["atsmc-dob"]], str(path),
                          title=f"ATSMC+DOB, T_d {d:g} s, tau {tau:g} s (Figs. 19-20)")
            written.append(path)
    key = (0.8, 0.2) if (0.8, 0.2) in results else pairs[0]
    res = results[key]
    for fig, names, title in (
            ("track_fig21_atsmc_vs_dob.png", ("atsmc", "atsmc-dob"), "ATSMC vs ATSMC+DOB"),
            ("track_fig22_pid_vs_dob.png", ("pid", "atsmc-dob"), "PID vs ATSMC+DOB"),
            ("track_stsmc_vs_dob.png", ("stsmc", "atsmc-dob"), "STSMC vs ATSMC+DOB")):
        path = fig_dir / fig
        plot_tracking([res[n] for n in names], str(path),
                      title=f"{title}, T_d {key[0]:g} s, tau {key[1]:g} s (Fig. 21-22)")
        written.append(path)
    path = fig_dir / "track_fig23_energy.png"
    plot_tracking([res[n] for n in NAMES], str(path), energy=True,
                  reference_work=reference_work,
                  title=f"all controllers, T_d {key[0]:g} s, tau {key[1]:g} s (Fig. 23)")
    written.append(path)
    if robust:
        path = fig_dir / "track_robustness_dob.png"
        plot_tracking([robust[c]["atsmc-dob"] for c in robust], str(path),
                      title="ATSMC+DOB under model mismatch and noise")
        written.append(path)
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two delay pairs, fewer cases")
    parser.add_argument("--benchmarks", default=str(REPO / "BENCHMARKS.md"))
    parser.add_argument("--figures", default=str(REPO / "docs" / "figures"))
    parser.add_argument("--speed-json", metavar="PROFILE.pkl",
                        help="only print the speed rows of this pickled profile as JSON")
    parser.add_argument("--repeats", type=int, default=5, help="speed repeats (--speed-json)")
    args = parser.parse_args(argv)
    t_start = time.perf_counter()
    vehicle, line = load_train(), load_interval()
    limits = compute_safety_limits(vehicle, line)
    scenario = (vehicle, line, limits)
    if args.speed_json:
        profile = pickle.loads(Path(args.speed_json).read_bytes())
        print(json.dumps(speed_rows(scenario, profile, args.repeats)))
        return 0
    pairs = PAIRS[::3] if args.quick else PAIRS
    profiles = {f"{m} {t:g} s": planned(scenario, t, m) for t, m in PLANS}
    for label, prof in profiles.items():
        e = profile_energy_j(prof, vehicle, line) / 1e3
        print(f"plan {label}: {prof.running_time_s:.2f} s, {e:,.0f} kJ")
    t8 = {}
    for label, prof in profiles.items():
        for d, tau in pairs:
            t8[(label, d, tau)] = res = run(scenario, prof, "atsmc-dob", d, tau)
            s = res.summary()
            print(f"T8 {label:14s} T_d {d:g} tau {tau:g}: e_v {s['avg_speed_error_mps']:.4f} "
                  f"stop {s['stop_error_m']:+.3f} arr {s['arrival_time_error_s']:+.2f} "
                  f"E {s['energy_excess_pct']:+.2f} % jerk {s['avg_jerk_mps3']:.4f} margin "
                  f"{s['min_safety_margin_mps']:+.3f} {verdict(s)}")
    head_rows = {}
    for hr in (HEADROOMS[::2] if args.quick else HEADROOMS):
        minimum = PlanningProblem(vehicle, line, 147.0, traction_share=hr[0],
                                  braking_share=hr[1],
                                  speed_margin_mps=hr[2]).track.minimum_running_time_s
        prof = profiles["rr-abc 147 s"] if hr == HEADROOM else planned(scenario, 147.0,
                                                                        "rr-abc", hr)
        head_rows[hr] = (minimum, [run(scenario, prof, "atsmc-dob", d, tau)
                                   for d, tau in pairs])
        print(f"headroom {hr}: {headroom_table({hr: head_rows[hr]})[-1]}")
    profile = profiles["rr-abc 153 s"]
    ref_energy = profile_energy_j(profile, vehicle, line) / 1e3
    ref_jerk = average_jerk_mps3(profile.t_s, profile.a_mps2)
    results = {}
    for d, tau in pairs:
        results[(d, tau)] = {n: run(scenario, profile, n, d, tau) for n in NAMES}
        for n in NAMES:
            s = results[(d, tau)][n].summary()
            print(f"T9 T_d {d:g} tau {tau:g} {n:10s} e_v {s['avg_speed_error_mps']:.4f} "
                  f"max {s['max_speed_error_mps']:.3f} stop {s['stop_error_m']:+.3f} "
                  f"arr {s['arrival_time_error_s']:+.2f} E {s['energy_excess_pct']:+.2f} % "
                  f"jerk {s['avg_jerk_mps3']:.4f} margin {s['min_safety_margin_mps']:.2f}")
    cases = {"mass +10 %": {"mass_error_pct": 10.0}, "mass -10 %": {"mass_error_pct": -10.0},
             "resistance +20 %": {"resistance_error_pct": 20.0},
             "resistance -20 %": {"resistance_error_pct": -20.0},
             "speed noise 0.02 m/s": {"speed_noise_std_mps": 0.02},
             "gusts 0.01 m/s^2": {"disturbance_std_mps2": 0.01}}
    if args.quick:
        cases = {k: cases[k] for k in ("mass +10 %", "resistance +20 %", "speed noise 0.02 m/s")}
    robust = {c: {n: run(scenario, profile, n, 0.8, 0.2, **kw) for n in NAMES}
              for c, kw in cases.items()}
    rob_lines = ["| case (T_d 0.8 s, tau 0.2 s) | controller | avg speed error [m/s] | "
                 "max speed error [m/s] | stop error [m] | arrival error [s] | "
                 "energy vs ref [%] | avg jerk [m/s^3] | safety margin [m/s] | ATP |",
                 "|---|---|---|---|---|---|---|---|---|---|"]
    for c, res in robust.items():
        for n in NAMES:
            s = res[n].summary()
            rob_lines.append(f"| {c} | {n} | {s['avg_speed_error_mps']:.4f} | "
                             f"{s['max_speed_error_mps']:.3f} | {s['stop_error_m']:+.3f} | "
                             f"{s['arrival_time_error_s']:+.2f} | {s['energy_excess_pct']:+.2f} "
                             f"| {s['avg_jerk_mps3']:.4f} | {s['min_safety_margin_mps']:+.3f} "
                             f"| {s['atp_interventions']} |")
            print(rob_lines[-1])
    # Mass +10 % where the reference leaves braking headroom (coast reference, mu_b 0.85).
    coast = coast_reference(vehicle, line, 153.0, limit=limits.safety)
    heavy_lines = ["| controller | avg speed error [m/s] | stop error [m] | arrival error [s] | "
                   "ATP |", "|---|---|---|---|---|"]
    for n in NAMES:
        s = run(scenario, coast, n, 0.8, 0.2, mass_error_pct=10.0).summary()
        heavy_lines.append(f"| {n} | {s['avg_speed_error_mps']:.4f} | {s['stop_error_m']:+.3f} "
                           f"| {s['arrival_time_error_s']:+.2f} | {s['atp_interventions']} |")
        print("heavy coast", heavy_lines[-1])
    speed_lines = speed(scenario, profile, 2 if args.quick else 5)
    print("\n".join(speed_lines))
    fig_dir = Path(args.figures)
    force = profile_traction_n(profile, vehicle, line)
    work = np.concatenate([[0.0], np.cumsum(force[:-1] * np.diff(profile.s_m))])
    written = figures(results, robust, fig_dir, (profile.t_s, work))
    t8_lines = table8(t8)
    t9, misses = table9(results, ref_energy)
    print("\n".join(t8_lines))
    print("ATSMC+DOB not first on:", misses or "none")
    rel = lambda p: p.relative_to(REPO) if p.is_relative_to(REPO) else p  # noqa: E731
    hr_text = f"{HEADROOM[0]:g}, {HEADROOM[1]:g}, {HEADROOM[2]:g} m/s"
    section = [
        "## Tracking control (paper Sec. 6.4-6.5, Tables 8-9)", "",
        "Generated by `python scripts/bench_tracking.py" + (" --quick" if args.quick else "")
        + "`; do not edit by hand. Qingdao Line 6 Zhuomashan -> Heluobu (2045 m), nominal "
        "train (339.6 t, gamma 0.08), 10 ms control and plant step, plant ATP on (EBI "
        "supervision), controllers with the defaults of `metro_ato/control/registry.py` "
        "(tuned by `scripts/tune_controllers.py` on the training sections of every bundled "
        f"train at {', '.join(f'{x:g}' for x in TRAINING_FACTORS)} x the minimum running time "
        "and (T_d, tau, speed noise) = "
        + ", ".join(f"({d:g}, {t:g}, {n:g})" for d, t, n in TUNING_CASES)
        + ", not on these evaluation cases; docs/CONTROL.md).", "",
        "References: the planner's profiles, `metro_ato.planning.api.plan` (RR-ABC with "
        f"seed {PLAN_SEED} and its default budget, or the exact optimum), tracking headroom "
        f"PlanningProblem(traction_share, braking_share, speed_margin_mps) = ({hr_text}), "
        "as the node graph plans them. Arrival error is T_D - T_R (> 0 early), T_D the "
        "profile's running time; stop error is final position minus the stop (> 0 overshoot). "
        "Targets: "
        "average speed error <= 0.05 m/s, |stop error| <= 0.1 m, |arrival error| <= 0.5 s, "
        "energy <= 1 % above the reference, average jerk <= 0.04 m/s^3, never above the "
        "safety limit (margin >= 0) and no ATP intervention.", "",
        *t8_lines, "",
        "### Tracking headroom of the plan (ATSMC+DOB, RR-ABC 147 s, all four delay pairs)",
        "", *headroom_table(head_rows), "",
        "The traction share stays 1: at 0.9 the 147 s trip is infeasible (see the minimum "
        "running times), and the departure against the holding brake removes the need for "
        "traction headroom at the start. The supervisor's overspeed guard "
        "(control/overspeed.py, docs/CONTROL.md) keeps every run under the safety limit and "
        "the ATP out of it, so the headroom no longer decides safety but tracking quality. "
        "Without braking and speed headroom (1, 1, 0) the plan runs on the safety limit "
        "itself and the guard trims the command wherever the plan's own traction gain "
        "F_t/m tau would take the train over it: the speed error and the stop error (the "
        "final brake trimmed) miss their targets. From 0.1 m/s every target is met here; "
        "without the guard 0.1 m/s was not enough (the plan reaches its cap at full "
        "traction, and F_t,max(v_cap)/m tau + the ATP's 0.02 m/s is about 0.195 m/s at tau "
        "0.4 s on this line). The graph keeps 0.2 m/s: it leaves the guard idle on the plans "
        "of every bundled line (BENCHMARKS.md, tracking on every line).", "",
        f"### Table 9: all controllers on the 153 s RR-ABC profile "
        f"({profile.running_time_s:.2f} s, {ref_energy:,.0f} kJ, average jerk "
        f"{ref_jerk:.4f} m/s^3; best in bold)", *t9, "",
        "ATSMC+DOB not first on a Table 9 index: "
        + ("none." if not misses else ""), *[f"- {m}" for m in misses], "",
        "Closing note (docs/CONTROL.md has the detail): all four controllers share the "
        "departure against the holding brake and the precision stop, so the stop error and "
        "the arrival error are mostly the stop function's (millimetres, hundredths of a "
        "second) and differ little between controllers; *energy* rewards under-tracking (a "
        "controller that lags in traction uses less than the reference itself).", "",
        "### Robustness on the 153 s RR-ABC profile (unknown to the controllers)", "",
        *rob_lines, "",
        "The plan uses 100 % of the nominal train's traction envelope and 90 % of its "
        "braking: a 10 % heavier train has 9 % less acceleration at full traction and only "
        "about 1 % braking headroom, so no controller can follow it: it falls behind in "
        "traction, arrives late, and stops long where the precision stop cannot brake "
        "harder than the envelope (see docs/CONTROL.md). Where the reference leaves "
        "braking headroom (the 153 s coast reference, mu_t 0.9, mu_b 0.85), mass +10 %, "
        "T_d 0.8 s, tau 0.2 s:", "", *heavy_lines, "",
        "(ATSMC and PID, without the observer, learn the weaker braking too late and stop "
        "long.)",
        "", "### Closed-loop speed (10 ms step, T_d 1.0 s, tau 0.3 s, whole run incl. ATP and "
        "KPIs)", "", *speed_lines, "",
        "Figures: " + ", ".join(f"`{rel(p)}`" for p in written) + ".",
        f"Benchmark wall time: {time.perf_counter() - t_start:.0f} s."]
    write_section("tracking", "\n".join(section), Path(args.benchmarks))
    print(f"wrote {len(written)} figures in {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
