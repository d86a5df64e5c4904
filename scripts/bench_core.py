#!/usr/bin/env python3
"""Core figures: safety-limit and minimum-running-time computation, mode-simulation speed.

Writes its section of BENCHMARKS.md (between `<!-- core:begin -->` and `<!-- core:end -->`)
and prints it. Usage: .venv/bin/python scripts/bench_core.py
"""
from __future__ import annotations

import os
import platform
import time
from pathlib import Path

from benchmarks_md import write_section

from metro_ato.io import load_interval, load_line, load_train
from metro_ato.safety import compute_safety_limits
from metro_ato.sim import Mode, Phase, minimum_running_time_s, simulate_phases

REPO = Path(__file__).resolve().parents[1]


def best_of(fn, repeat=3):
    best, value = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - t0)
    return best, value


def main() -> None:
    cases = [("Qingdao L6 Zhuomashan-Heluobu", None, None, 0, 1),
             ("TTOBench CH_Stadelhofen_Altstetten 0-1 / FLIRT",
              "ttobench:CH_Stadelhofen_Altstetten",
              "ttobench:CH_Stadler_FLIRT_TPF", 0, 1),
             ("TTOBench 00_reference 2-3 (34.8 km) / FLIRT",
              "ttobench:00_reference",
              "ttobench:CH_Stadler_FLIRT_TPF", 2, 3)]
    rows = []
    for name, line_path, train_path, i, j in cases:
        vehicle = load_train(str(train_path) if train_path else None)
        line = load_interval(str(line_path) if line_path else None, i, j)
        t_lim, limits = best_of(lambda: compute_safety_limits(vehicle, line))
        t_min, t_safe = best_of(lambda: minimum_running_time_s(vehicle, line, limits.safety))
        t_line = minimum_running_time_s(vehicle, line)
        rows.append(f"| {name} | {line.length_m:.0f} | {t_line:.2f} | {t_safe:.2f} | "
                    f"{t_lim * 1e3:.0f} | {t_min * 1e3:.0f} |")
    vehicle, line = load_train(), load_interval()
    phases = [Phase(Mode.TRACTION, until_s_m=700), Phase(Mode.CRUISE, until_s_m=1400),
              Phase(Mode.COAST, until_s_m=1650), Phase(Mode.BRAKE)]
    t_sim, run = best_of(lambda: simulate_phases(vehicle, line, phases, dt_s=0.01))
    us_per_step = t_sim / len(run.t_s) * 1e6
    text = "\n".join([
        "## Core (model, safety limits, simulation)",
        "",
        f"Measured {time.strftime('%Y-%m-%d')} on {platform.machine()}, Python "
        f"{platform.python_version()}, best of 3 (wall clock; load average "
        f"{os.getloadavg()[0]:.1f} at the end on {os.cpu_count()} shared cores), with "
        "`.venv/bin/python scripts/bench_core.py`.",
        "",
        "| interval | length [m] | min time, line limits [s] | min time, safety limit [s] | "
        "safety limits [ms] | fastest run [ms] |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        f"`simulate_phases` (scalar stepping, 10 ms step, Qingdao): {us_per_step:.1f} us per step "
        f"({len(run.t_s)} steps, {0.01 / (us_per_step * 1e-6):.0f}x real time).",
    ])
    print(text)
    write_section("core", text)


if __name__ == "__main__":
    main()
