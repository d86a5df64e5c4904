#!/usr/bin/env python3
"""The default scenario through the whole node graph (recording on, lockstep, 10 ms step)
against the core-only closed loop of the same profile, measured in one run.

Writes its section of BENCHMARKS.md (between `<!-- graph:begin -->` and `<!-- graph:end -->`)
and prints it. Usage: .venv/bin/python scripts/bench_graph.py [--repeat N] [--processes]
"""
from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from benchmarks_md import write_section

REPO = Path(__file__).resolve().parents[1]


def graph_trip(scenario, executor: str, domain: int):
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.analysis.recorded_run import load_recorded_run
    from metro_ato.nodes.graph import GraphRun

    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    mcap = Path(tempfile.mkdtemp()) / "run.mcap"
    graph = GraphRun(scenario, context, str(mcap), executor_kind=executor)
    try:
        outcome = graph.run_trip()
        plant = graph.nodes["train_plant"]
        wall = plant.wall_finished_s - plant.wall_departed_s
        sim = plant.k * plant.params.dt_s
        messages = sum(graph.nodes["recorder"].received.values())
    finally:
        graph.close()
        rclpy.shutdown(context=context)
    return outcome, sim, wall, messages, load_recorded_run(str(mcap))


def core_trip(run, scenario):
    from metro_ato.control.closed_loop import run_closed_loop
    from metro_ato.control.registry import make_controller
    from metro_ato.plant.tables import TrainTables
    from metro_ato.plant.train_plant import PlantParams, TrainPlant

    v, line = run.vehicle, run.line
    plant = TrainPlant(v, line, PlantParams(delay_s=scenario.delay_s, lag_s=scenario.lag_s,
                                            dt_s=scenario.dt_s))
    controller = make_controller(scenario.controller, scenario.delay_s, scenario.lag_s,
                                 scenario.dt_s, envelope=TrainTables(v, line))
    start = time.perf_counter()
    result = run_closed_loop(run.profile, controller, plant)
    return result, time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--executor", choices=("events", "single"), default="events")
    args = p.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from metro_ato.nodes.graph import Scenario
    scenario = Scenario()
    rows = []
    for i in range(args.repeat):
        outcome, sim, wall, messages, run = graph_trip(scenario, args.executor, 90 + i)
        core, core_wall = core_trip(run, scenario)
        rows.append((sim / wall, core.kpis.running_time_s / core_wall, messages / wall, wall,
                     outcome))
        print(f"run {i + 1}: graph {sim / wall:.1f}x real time ({wall:.2f} s wall, "
              f"{messages / wall:.0f} msg/s recorded), core {rows[-1][1]:.0f}x, {outcome}",
              flush=True)
    best = max(rows)
    load = os.getloadavg()[0]
    text = "\n".join([
        "## Node graph (issue 5)",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {platform.machine()}, Python "
        f"{platform.python_version()}, load average {load:.1f} at the end, with "
        f"`.venv/bin/python scripts/bench_graph.py --repeat {args.repeat}`. Default scenario "
        "(Qingdao, 147 s, RR-ABC, ATSMC+DOB, T_d 0.8 s, tau 0.2 s), one process, "
        f"{args.executor} executor, lockstep, 10 ms step, recording on; the trip only (planning "
        "excluded). The core loop is `run_closed_loop` on the recorded profile, same run.",
        "",
        "| run | graph [x real time] | core closed loop [x real time] | ratio core/graph | "
        "recorded [msg/s] |",
        "|---|---|---|---|---|",
        *[f"| {i + 1} | {g:.1f} | {c:.0f} | {c / g:.0f} | {m:.0f} |"
          for i, (g, c, m, _, _) in enumerate(rows)],
        "",
        f"Best graph run: {best[0]:.1f}x real time (target >= 30x, goal 50x).",
    ])
    print(text)
    write_section("graph", text)


if __name__ == "__main__":
    main()
