#!/usr/bin/env python3
"""Regenerate the energy section of BENCHMARKS.md (energy at the current collector).

1. ms-eetc comparison: TTOBench CH_Stadelhofen_Altstetten stop 0 -> 1, CH_Stadler_FLIRT_TPF
   with regenerative braking, T = 107.6 s, receptivity 1, no auxiliaries, the electric brake
   down to standstill (ms-eetc models no fade-out), under the line limits: the exact method's
   net electrical optimum against ms-eetc's published figures, and its certified gap.
2. The saving of regeneration-aware planning: on the Qingdao interval at 147 s and on a
   Yizhuang section (CN_Songjiazhuang_Yizhuang stop 1 -> 2, CN_Beijing_Subway, 95 s), the net
   energy of the net-optimal plan against the net energy of the traction-optimal plan, for
   receptivity 1.0, 0.5 and 0 (the train files' efficiencies, fade-out and auxiliaries; also
   at a relaxed trip time); the round-trip efficiency swept on the Yizhuang section; and
   RR-ABC with either objective on Qingdao.
3. Tracking: ATSMC+DOB at the four (T_d, tau) pairs of Table 8 on the exact net-optimal and
   traction-optimal Qingdao profiles (147 s, the launcher's headroom), against the targets.

    python scripts/bench_energy.py            # a few minutes
    python scripts/bench_energy.py --quick    # parts 1-2 only, receptivity 1 and 0
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace

import numpy as np

from metro_ato.io import load_interval, load_train
from metro_ato.model.energy import with_supply
from metro_ato.planning.api import plan
from metro_ato.planning.optimal import certified_gap
from metro_ato.planning.problem import PlanningProblem
from metro_ato.safety import compute_safety_limits

from benchmarks_md import write_section  # noqa: E402  (scripts/ is on sys.path)

MS_EETC = {"drawn_kJ": 14639.0, "regenerated_kJ": 18344.0, "net_kJ": -3705.0}
MS_EETC_TARGET = 0.005   # net no more than 0.5 % of the energy drawn above ms-eetc's
GAP_TARGET = 0.01        # certified gap <= 1 % of the energy drawn
RECEPTIVITIES = (1.0, 0.5, 0.0)
EFFICIENCIES = (1.0, 0.98, 0.95, 0.9, 0.8)
CASES = (("Qingdao L6, 2045 m, 147 s", "qingdao", None, 0, 147.0),
         ("Qingdao L6, 2045 m, 170 s", "qingdao", None, 0, 170.0),
         ("Yizhuang stop 1 -> 2, 1275 m, 95 s", "ttobench:CN_Beijing_Subway",
          "ttobench:CN_Songjiazhuang_Yizhuang", 1, 95.0),
         ("Yizhuang stop 1 -> 2, 1275 m, 110 s", "ttobench:CN_Beijing_Subway",
          "ttobench:CN_Songjiazhuang_Yizhuang", 1, 110.0))


def timed(problem, method="optimal", **kwargs):
    start = time.process_time()
    result = plan(problem, method, **kwargs)
    return result, time.process_time() - start


def ms_eetc_section() -> tuple[list[str], dict]:
    vehicle = load_train("ttobench:CH_Stadler_FLIRT_TPF")
    vehicle = replace(vehicle, electrical=replace(vehicle.electrical, fade_speed_mps=0.0,
                                                  receptivity=1.0, auxiliary_power_w=0.0))
    line = load_interval("ttobench:CH_Stadelhofen_Altstetten", 0, 1)
    rows, out = [], {}
    for objective in ("net", "traction"):
        problem = PlanningProblem(vehicle, line, 107.6, speed_limit="line", objective=objective)
        result, cpu = timed(problem)
        el = result.electrical
        gap = certified_gap(problem, el.net_j if objective == "net" else result.energy_j,
                            result.lower_bound_j, el)
        out[objective] = (result, el, gap, cpu)
        rows.append(f"| exact, objective {objective} | {el.drawn_j / 1e3:,.0f} | "
                    f"{el.regenerated_j / 1e3:,.0f} | {el.net_j / 1e3:,.0f} | "
                    f"{result.lower_bound_j / 1e3:,.0f} ({objective}) | {100 * gap:.3f} % | "
                    f"{result.running_time_s:.2f} | {cpu:.1f} |")
    result, el, gap, cpu = out["net"]
    excess = (el.net_j / 1e3 - MS_EETC["net_kJ"]) / MS_EETC["drawn_kJ"]
    lines = [
        "### ms-eetc comparison: CH_Stadelhofen_Altstetten 0 -> 1, CH_Stadler_FLIRT_TPF, 107.6 s",
        "",
        "Regenerative braking, receptivity 1, no auxiliaries, electric brake to standstill "
        "(ms-eetc models no fade-out), traction and braking efficiency 90 % (the train file), "
        "line limits, 10 m grid.",
        "",
        "| plan | drawn [kJ] | regenerated [kJ] | net [kJ] | certified bound [kJ] | gap "
        "(of drawn for net) | running time [s] | CPU [s] |",
        "|---|---|---|---|---|---|---|---|",
        f"| ms-eetc (published) | {MS_EETC['drawn_kJ']:,.0f} | {MS_EETC['regenerated_kJ']:,.0f} "
        f"| {MS_EETC['net_kJ']:,.0f} | - | - | 107.6 | - |",
        *rows,
        "",
        f"Net optimum minus ms-eetc's net: {el.net_j / 1e3 - MS_EETC['net_kJ']:+,.0f} kJ = "
        f"{100 * excess:+.3f} % of ms-eetc's drawn energy (target <= "
        f"{100 * MS_EETC_TARGET:g} %: {'met' if excess <= MS_EETC_TARGET else 'MISSED'}); "
        f"certified gap {100 * gap:.3f} % of the drawn energy (target <= {100 * GAP_TARGET:g} "
        f"%: {'met' if gap <= GAP_TARGET else 'MISSED'}).",
    ]
    return lines, {"excess": excess, "gap": gap}


def saving_section(receptivities) -> list[str]:
    lines = ["### Net energy: net-optimal against traction-optimal plans (exact method)", "",
             "Each train file's efficiencies, fade-out speed and auxiliary power (Qingdao: 70 "
             "%, 80 %, 5 km/h, 180 kW; Beijing Subway: 70 %, 80 %, 5 km/h, none); the "
             "traction-optimal plan is the same at every receptivity, its net energy is "
             "counted at each. Saving = traction-optimal's net - net-optimal's net, in kJ and "
             "in per cent of the traction-optimal plan's drawn energy.", "",
             "| case | receptivity | traction-optimal: traction work / net [kJ] | "
             "net-optimal: traction work / drawn / regenerated / net [kJ] | saving | "
             "certified gap (of drawn) | CPU [s] |",
             "|---|---|---|---|---|---|---|"]
    for name, train, line_name, stop, trip in CASES:
        base = load_train(train)
        line = load_interval(line_name, stop, stop + 1)
        trac, _ = timed(PlanningProblem(base, line, trip))
        for r in receptivities:
            vehicle = with_supply(base, receptivity=r)
            counted = PlanningProblem(vehicle, line, trip).track.electrical_energy(
                0.5 * trac.profile.v_mps ** 2)
            problem = PlanningProblem(vehicle, line, trip, objective="net")
            net, cpu = timed(problem)
            el = net.electrical
            gap = certified_gap(problem, el.net_j, net.lower_bound_j, el)
            saving = counted.net_j - el.net_j
            lines.append(
                f"| {name} | {r:g} | {trac.energy_j / 1e3:,.0f} / {counted.net_j / 1e3:,.0f} | "
                f"{net.energy_j / 1e3:,.0f} / {el.drawn_j / 1e3:,.0f} / "
                f"{el.regenerated_j / 1e3:,.0f} / {el.net_j / 1e3:,.0f} | "
                f"{saving / 1e3:,.0f} kJ ({100 * saving / counted.drawn_j:.2f} %) | "
                f"{100 * gap:.3f} % | {cpu:.1f} |")
    return lines


def efficiency_section() -> list[str]:
    """Where regeneration-aware planning starts to pay: the round trip eta_t eta_b swept."""
    base = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 1, 2)
    lines = ["", "Round-trip efficiency swept (Yizhuang stop 1 -> 2, CN_Beijing_Subway chain "
             "with eta_t = eta_b, 110 s, receptivity 1, fade-out 5 km/h):", "",
             "| eta_t = eta_b | traction-optimal net [kJ] | net-optimal net [kJ] | saving | "
             "certified gap (of drawn) |", "|---|---|---|---|---|"]
    for eta in EFFICIENCIES:
        vehicle = replace(base, electrical=replace(base.electrical, traction_efficiency=eta,
                                                   regeneration_efficiency=eta))
        trac = plan(PlanningProblem(vehicle, line, 110.0), "optimal")
        problem = PlanningProblem(vehicle, line, 110.0, objective="net")
        counted = problem.track.electrical_energy(0.5 * trac.profile.v_mps ** 2)
        net = plan(problem, "optimal")
        el = net.electrical
        saving = counted.net_j - el.net_j
        gap = certified_gap(problem, el.net_j, net.lower_bound_j, el)
        lines.append(f"| {eta:g} | {counted.net_j / 1e3:,.0f} | {el.net_j / 1e3:,.0f} | "
                     f"{saving / 1e3:,.0f} kJ ({100 * saving / counted.drawn_j:.2f} % of drawn)"
                     f" | {100 * gap:.3f} % |")
    return lines


def heuristic_section() -> list[str]:
    vehicle = load_train("qingdao")
    line = load_interval("qingdao")
    lines = ["", "RR-ABC (seed 1, default budget) on Qingdao at 147 s, receptivity 1:", "",
             "| objective | traction work [kJ] | drawn [kJ] | regenerated [kJ] | net [kJ] | "
             "time error [s] | CPU [s] |", "|---|---|---|---|---|---|---|"]
    for objective in ("traction", "net"):
        problem = PlanningProblem(vehicle, line, 147.0, objective=objective)
        result, cpu = timed(problem, "rr-abc", rng=np.random.default_rng(1))
        el = result.electrical
        lines.append(f"| {objective} | {result.energy_j / 1e3:,.0f} | {el.drawn_j / 1e3:,.0f} | "
                     f"{el.regenerated_j / 1e3:,.0f} | {el.net_j / 1e3:,.0f} | "
                     f"{result.time_error_s:+.2f} | {cpu:.1f} |")
    return lines


def tracking_section() -> list[str]:
    from bench_tracking import HEADROOM, PAIRS, run, verdict
    vehicle = load_train("qingdao")
    line = load_interval("qingdao")
    scenario = (vehicle, line, compute_safety_limits(vehicle, line))
    lines = ["### Tracking a net-optimal profile (ATSMC+DOB, Table 8 pairs)", "",
             "Exact plans of Qingdao at 147 s with the launcher's headroom "
             f"{HEADROOM}; targets as in the tracking section.", "",
             "| profile | T_d, tau [s] | arrival error [s] | stop error [m] | avg speed error "
             "[m/s] | energy vs reference [%] | net electrical [kJ] | targets |",
             "|---|---|---|---|---|---|---|---|"]
    for objective in ("traction", "net"):
        problem = PlanningProblem(vehicle, line, 147.0, traction_share=HEADROOM[0],
                                  braking_share=HEADROOM[1], speed_margin_mps=HEADROOM[2],
                                  objective=objective)
        profile = plan(problem, "optimal").profile
        for delay, lag in PAIRS:
            s = run(scenario, profile, "atsmc-dob", delay, lag).summary()
            lines.append(f"| {objective}-optimal | {delay:g}, {lag:g} | "
                         f"{s['arrival_time_error_s']:+.2f} | {s['stop_error_m']:+.3f} | "
                         f"{s['avg_speed_error_mps']:.4f} | {s['energy_excess_pct']:+.2f} | "
                         f"{s['net_electrical_kJ']:,.0f} | {verdict(s)} |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    start = time.time()
    first, _ = ms_eetc_section()
    lines = first + [""] + saving_section((1.0, 0.0) if args.quick else RECEPTIVITIES)
    if not args.quick:
        lines += efficiency_section() + heuristic_section() + [""] + tracking_section()
    command = "python scripts/bench_energy.py" + (" --quick" if args.quick else "")
    load = os.getloadavg()
    header = ["## Energy at the current collector", "",
              f"`{command}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
              f"{time.time() - start:.0f} s wall, load average {load[0]:.2f} / {load[1]:.2f} "
              "(2 shared cores); CPU times are time.process_time of one plan.", ""]
    text = "\n".join(header + lines)
    print(text)
    write_section("energy", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
