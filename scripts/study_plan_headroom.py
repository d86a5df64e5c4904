"""Plan headroom on the training sections only (docs/CONTROL.md, "Plan headroom"): RR-ABC
seed 1 plans of metro_ato.control.tuning.TRAINING_SECTIONS at TRAINING_FACTORS for a grid of
traction and braking shares (speed margin as given), tracked by ATSMC+DOB at TUNING_PAIRS;
prints, per share pair, the runs meeting every target, the median / worst index, the plans'
own jerk and their excess over the envelopes (bench_lines_tracking.plan_check).

    python scripts/study_plan_headroom.py 1.0,0.9,0.8 0.9,0.75 0.2 out/headroom.json
"""
from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from datetime import date
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_lines_tracking import TARGETS, meets, plan_check  # noqa: E402
from benchmarks_md import write_section  # noqa: E402
from metro_ato.control import make_controller, run_closed_loop
from metro_ato.control.tuning import (TRAINING_FACTORS, TRAINING_SECTIONS, TRAINING_TRAINS,
                                      TUNING_PAIRS)
from metro_ato.io import load_train
from metro_ato.metrics import average_jerk_mps3
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.planning.api import plan
from metro_ato.planning.problem import PlanningProblem
from metro_ato.safety import compute_safety_limits
from metro_ato.sweep.scenario import interval


def job(args: tuple) -> list[dict]:
    """One training section at every training factor and pair, for one share pair."""
    line_name, (direction, sec), tr, br, margin = args
    vehicle = load_train(TRAINING_TRAINS[line_name])
    line = interval(line_name, sec, sec + 1, direction)
    limits = compute_safety_limits(vehicle, line)
    kw = dict(traction_share=tr, braking_share=br, speed_margin_mps=margin)
    tmin = PlanningProblem(vehicle, line, 1e6, **kw).track.minimum_running_time_s
    rows = []
    for f in TRAINING_FACTORS:
        prof = plan(PlanningProblem(vehicle, line, round(f * tmin, 2), **kw), method="rr-abc",
                    rng=np.random.default_rng(1)).profile
        rj = average_jerk_mps3(prof.t_s, prof.a_mps2)
        beyond, _ = plan_check(prof, vehicle, line)
        for d, lag in TUNING_PAIRS:
            plant = TrainPlant(vehicle, line, PlantParams(delay_s=d, lag_s=lag), limits=limits)
            ctrl = make_controller("atsmc-dob", d, lag, envelope=plant.nominal_tables)
            s = run_closed_loop(prof, ctrl, plant, limit=limits.safety).summary()
            row = {k: s[k] for k in list(TARGETS) + ["stopped"]}
            row.update(line=line_name, direction=direction, section=sec, factor=f, delay=d,
                       tr=tr, br=br, margin=margin, tmin=tmin, ref_jerk=rj, beyond=beyond)
            row["meets"] = meets(row)
            rows.append(row)
    return rows


def score(r: dict) -> float:
    """The tuning procedure's score of one run (metro_ato.control.tuning)."""
    return (abs(r["arrival_time_error_s"]) / 0.5 + max(r["energy_excess_pct"], 0.0) / 1.0
            + r["avg_jerk_mps3"] / 0.04 + r["avg_speed_error_mps"] / 0.05
            + abs(r["stop_error_m"]) / 0.1 + (0 if r["stopped"] else 100)
            + 10 * r["atp_interventions"])


def render(rows: list[dict], command: str) -> str:
    """The BENCHMARKS.md section: one line per (traction, braking) share pair."""
    out = [f"## Plan headroom on the training sections ({date.today().isoformat()})", "",
           f"`{command}`; ATSMC+DOB on RR-ABC (seed 1) plans of the training sections "
           "(metro_ato.control.tuning.TRAINING_SECTIONS) at TRAINING_FACTORS x their minimum "
           "running time with these shares, tracked at TUNING_PAIRS; no held-out section. "
           "Score: the tuning procedure's (mean over runs). Beyond: the plans' integrated "
           "excess over the envelopes (bench_lines_tracking.plan_check).", "",
           "| traction | braking | runs meeting every target | speed error [m/s] median / "
           "worst | jerk [m/s^3] median / worst | arrival error [s] worst | plan beyond the "
           "envelopes, worst [m/s] | score | min. running time, mean [s] |",
           "|---|---|---|---|---|---|---|---|---|"]
    for tr, br in sorted({(r["tr"], r["br"]) for r in rows}, reverse=True):
        g = [r for r in rows if r["tr"] == tr and r["br"] == br]
        ev = [r["avg_speed_error_mps"] for r in g]
        jk = [r["avg_jerk_mps3"] for r in g]
        out.append(f"| {tr:g} | {br:g} | {sum(r['meets'] for r in g)}/{len(g)} | "
                   f"{np.median(ev):.4f} / {max(ev):.4f} | {np.median(jk):.4f} / {max(jk):.4f}"
                   f" | {max(abs(r['arrival_time_error_s']) for r in g):.2f} | "
                   f"{max(r['beyond'] for r in g):.3f} | {np.mean([score(r) for r in g]):.3f}"
                   f" | {np.mean([r['tmin'] for r in g]):.2f} |")
    return "\n".join(out + [""])


def main() -> int:
    if len(sys.argv) != 5:
        print("usage: study_plan_headroom.py TRACTION,... BRAKING,... MARGIN_MPS OUT.json",
              file=sys.stderr)
        return 2
    trs = [float(x) for x in sys.argv[1].split(",")]
    brs = [float(x) for x in sys.argv[2].split(",")]
    margin, out = float(sys.argv[3]), sys.argv[4]
    jobs = [(ln, s, tr, br, margin) for tr in trs for br in brs
            for ln, secs in TRAINING_SECTIONS.items() for s in secs]
    rows: list[dict] = []
    with ProcessPoolExecutor(2) as pool:
        for r in pool.map(job, jobs):
            rows += r
    Path(out).write_text(json.dumps(rows, indent=1))
    text = render(rows, "python scripts/study_plan_headroom.py " + " ".join(sys.argv[1:]))
    print(text)
    write_section("plan-headroom", text)
    for tr in trs:
        for br in brs:
            g = [r for r in rows if r["tr"] == tr and r["br"] == br]
            cells = "  ".join(f"{k} med {np.median([abs(r[k]) for r in g]):.4f} max "
                              f"{max(abs(r[k]) for r in g):.4f}"
                              for k in ("avg_speed_error_mps", "avg_jerk_mps3",
                                        "energy_excess_pct", "arrival_time_error_s"))
            print(f"tr {tr} br {br}: meets {sum(r['meets'] for r in g)}/{len(g)}  {cells}"
                  f"  plan jerk max {max(r['ref_jerk'] for r in g):.4f}, beyond max "
                  f"{max(r['beyond'] for r in g):.3f} m/s, score mean "
                  f"{np.mean([score(r) for r in g]):.3f}, min. running time "
                  f"{np.mean([r['tmin'] for r in g]):.2f} s (mean)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
