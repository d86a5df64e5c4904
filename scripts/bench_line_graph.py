#!/usr/bin/env python3
"""The line service through the node graph: regenerate the line-graph section of BENCHMARKS.md.

    .venv/bin/python scripts/bench_line.py --graph                 # stops 0..13, up and back
    .venv/bin/python scripts/bench_line.py --graph --to-stop 6     # a reduced line

On ttobench:CN_Songjiazhuang_Yizhuang with ttobench:CN_Beijing_Subway, 30 s dwell, 8 %
supplement, through `scripts/run_ato.py` (one process, lockstep, recording): (1) up and back
without injected faults: real-time factor (wall clock and per process CPU second, from the
departure on; the planning before it apart), every station's deviation from the timetable, the
energy against the plan, the stop errors; (2) up with a 20 s dwell extension at stop 4, with
and without re-planning: the terminus deviation and the energy of each. The figures come from
each run's summary.json (KPIs from the MCAP alone).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from benchmarks_md import write_section  # noqa: E402  (scripts/ is on sys.path)

ROOT = Path(__file__).resolve().parents[1]
BASE = ["--line", "ttobench:CN_Songjiazhuang_Yizhuang", "--train", "ttobench:CN_Beijing_Subway",
        "--dwell", "30", "--supplement", "8", "--no-plots", "--overwrite"]


def run(out: Path, *options: str) -> dict:
    """One run_ato.py run; its summary.json."""
    cmd = [sys.executable, str(ROOT / "scripts" / "run_ato.py"), *BASE, "--out", str(out),
           *options]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - start
    summary = json.loads((out / "summary.json").read_text())
    summary["bench_wall_s"] = wall
    summary["exit"] = proc.returncode
    print(f"  {' '.join(options)}: exit {proc.returncode}, {wall:.0f} s wall", flush=True)
    return summary


def describe(summary: dict) -> list[str]:
    s = summary["service"]
    run_info = summary["run"]
    dev = [abs(x["arrival_deviation_s"]) for x in s["stations"] if "arrival_deviation_s" in x]
    dep = [abs(x["departure_deviation_s"]) for x in s["stations"]
           if "departure_deviation_s" in x]
    return [f"{run_info.get('real_time_factor', float('nan')):.1f}x / "
            f"{run_info.get('real_time_per_cpu_s', float('nan')):.1f}x",
            f"{run_info.get('before_departure_wall_s', float('nan')):.0f}",
            f"{s['legs_run']} / {s['legs']}", f"{max(dev):.2f} / {max(dep):.2f}",
            f"{s['terminus_deviation_s']:+.2f}", f"{s['energy_kJ']:.0f} / "
            f"{s['planned_energy_kJ']:.0f} ({s['energy_vs_plan_pct']:+.2f} %)",
            f"{s['max_stop_error_m'] * 1e3:.1f}", f"{s['replans']}",
            "-" if s["replan_latency_max_s"] is None else
            f"{s['replan_latency_median_s']:.2f} / {s['replan_latency_max_s']:.2f}"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from-stop", type=int, default=0)
    p.add_argument("--to-stop", type=int, default=13)
    p.add_argument("--extension-stop", type=int, default=4)
    p.add_argument("--work", default=str(ROOT / "out" / "bench_line_graph"))
    p.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    args = p.parse_args(argv)
    work = Path(args.work)
    stops = ["--from-stop", str(args.from_stop), "--to-stop", str(args.to_stop)]
    load = os.getloadavg()
    cases = [("up and back, no faults", run(work / "round", *stops, "--return")),
             (f"up, +20 s dwell at stop {args.extension_stop}, re-planning",
              run(work / "late", *stops, "--dwell-extension", f"{args.extension_stop}:20")),
             (f"up, +20 s dwell at stop {args.extension_stop}, no re-planning",
              run(work / "late_baseline", *stops, "--dwell-extension",
                  f"{args.extension_stop}:20", "--no-replan"))]
    load_after = os.getloadavg()
    header = ["case", "real time: wall / per CPU second", "before the departure [s wall]",
              "legs run", "max arrival / departure deviation [s]",
              "terminus [s]", "energy driven / planned [kJ]", "max stop error [mm]",
              "re-plans", "re-plan latency median / max [s wall]"]
    rows = [[name, *describe(summary)] for name, summary in cases]
    md = ["## Line service through the node graph (`scripts/bench_line.py --graph`)", "",
          f"Command: `.venv/bin/python scripts/bench_line.py --graph --from-stop "
          f"{args.from_stop} --to-stop {args.to_stop}` on {time.strftime('%Y-%m-%d')}; "
          "ttobench:CN_Songjiazhuang_Yizhuang with ttobench:CN_Beijing_Subway, 30 s dwell, 8 % "
          "supplement, ATSMC+DOB, T_d 0.8 s, tau 0.2 s, one process, lockstep, recording. "
          f"Load average {load[0]:.1f} before, {load_after[0]:.1f} after (2 cores shared: "
          "the real-time factor is the wall-clock figure of a loaded machine; per CPU second: "
          "the simulated time over the process's CPU time, every thread). The real-time factor "
          "counts the service from the departure on; the whole service is planned before it "
          "(the time before the departure: graph start, matching, planning).", "",
          "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(r) + " |" for r in rows]
    write_section("line-graph", "\n".join(md), Path(args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
