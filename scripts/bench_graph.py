#!/usr/bin/env python3
"""The default scenario through the whole node graph (recording on, lockstep, 10 ms step)
against the core-only closed loop of the same profile, measured in one run.

Each repeat runs the graph three times: as `run_ato.py` builds it (a run id in every message,
the launcher reads /clock for the shared sim time), without a run id (nodes that accept any
run: the cost of the per-message run check is the difference), and with `clock_from_recorder`
(the recorder's /clock subscription drives the shared sim time: one /clock reader); then the
core loop. Besides the wall-clock speed it
reports the CPU time of the spinning thread per step: on this shared 2-core machine the wall
clock also counts the time other processes held the CPU, the CPU time does not.

Writes its section of BENCHMARKS.md (between `<!-- graph:begin -->` and `<!-- graph:end -->`)
and prints it. Usage: .venv/bin/python scripts/bench_graph.py [--repeat N] [--executor K]
"""
from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import metro_ato
from benchmarks_md import write_section

REPO = Path(__file__).resolve().parents[1]
# config -> (clock from the recorder, a run id in every message)
CONFIGS = {"default": (False, True), "no run id": (False, False),
           "clock from recorder": (True, True)}


def _stamp_cpu_time():
    """Note the spinning thread's CPU time at the departure and at the end of the trip (two
    calls per trip, nothing per step)."""
    from metro_ato.nodes.plant_node import TrainPlantNode

    depart, finish = TrainPlantNode._maybe_depart, TrainPlantNode._finish

    def stamped_depart(self):
        was_departed = self.trips.departed
        depart(self)
        if self.trips.departed and not was_departed:
            self.thread_departed_s = time.thread_time()

    def stamped_finish(self, *args, **kwargs):
        self.thread_finished_s = time.thread_time()
        finish(self, *args, **kwargs)

    TrainPlantNode._maybe_depart, TrainPlantNode._finish = stamped_depart, stamped_finish


def graph_trip(scenario, executor: str, domain: int, clock_from_recorder: bool):
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.analysis.recorded_run import load_recorded_run
    from metro_ato.nodes.graph import GraphRun

    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    mcap = Path(tempfile.mkdtemp()) / "run.mcap"
    graph = GraphRun(scenario, context, str(mcap), executor_kind=executor,
                     clock_from_recorder=clock_from_recorder)
    try:
        outcome = graph.run_trip()
        plant = graph.nodes["train_plant"]
        wall = plant.times.wall_finished_s - plant.times.wall_departed_s
        cpu = plant.thread_finished_s - plant.thread_departed_s
        steps = plant.trips.trip.k + plant.trips.trip.lead_steps
        messages = sum(graph.nodes["recorder"].received.values())
    finally:
        graph.close()
        rclpy.shutdown(context=context)
    return {"outcome": outcome, "sim": plant.trips.trip.k * plant.params.dt_s, "wall": wall, "cpu": cpu,
            "steps": steps, "messages": messages, "run": load_recorded_run(str(mcap))}


def core_trip(run, scenario):
    from metro_ato.control.closed_loop import run_closed_loop
    from metro_ato.control.registry import make_controller
    from metro_ato.model.tables import TrainTables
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
    from dataclasses import replace

    from metro_ato.launch.isolation import release_domain_id, reserve_domain_id
    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.identity import new_run_id
    _stamp_cpu_time()
    rows = []
    load_start = os.getloadavg()[0]
    domain = reserve_domain_id()
    for i in range(args.repeat):
        for config, (from_recorder, with_run_id) in CONFIGS.items():
            scenario = replace(Scenario(), run_id=new_run_id() if with_run_id else "")
            trip = graph_trip(scenario, args.executor, domain, from_recorder)
            core, core_wall = core_trip(trip["run"], scenario)
            row = {"repeat": i + 1, "config": config, **trip,
                   "speed": trip["sim"] / trip["wall"], "cpu_speed": trip["sim"] / trip["cpu"],
                   "core": core.kpis.running_time_s / core_wall, "load": os.getloadavg()[0]}
            rows.append(row)
            print(f"run {i + 1} {config}: graph {row['speed']:.1f}x real time ({trip['wall']:.2f} s"
                  f" wall, {trip['cpu'] / trip['steps'] * 1e6:.0f} us CPU per step, "
                  f"{row['cpu_speed']:.1f}x per CPU second), core {row['core']:.0f}x, "
                  f"{trip['outcome']}, load {row['load']:.1f}", flush=True)
    release_domain_id(domain)
    best = {c: max(r["speed"] for r in rows if r["config"] == c) for c in CONFIGS}
    best_cpu = {c: max(r["cpu_speed"] for r in rows if r["config"] == c) for c in CONFIGS}
    text = "\n".join([
        "## Node graph",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {platform.machine()}, Python "
        f"{platform.python_version()}, 2 cores shared with other jobs: load average "
        f"{load_start:.1f} at the start, per run below, with "
        f"`.venv/bin/python scripts/bench_graph.py --repeat {args.repeat}`. Default scenario "
        "(Qingdao, 147 s, RR-ABC, ATSMC+DOB, T_d 0.8 s, tau 0.2 s), one process, "
        f"{args.executor} executor, lockstep, 10 ms step, recording on; the trip only (planning "
        f"excluded). Core: {metro_ato.BUILD}. The core loop is `run_closed_loop` on the "
        "recorded profile, same run. "
        "*default*: the graph as `run_ato.py` builds it (a run id in every message; the "
        "launcher's /clock subscription drives the nodes' sim clocks); *no run id*: the same "
        "nodes accepting any run (the difference is the cost of the per-message run check); "
        "*clock from recorder*: `GraphRun(clock_from_recorder=True)`, "
        "the recorder's /clock subscription drives them (one /clock reader less). CPU = CPU "
        "time of the spinning thread, which runs every callback; the wall clock also counts "
        "the time other processes held the CPU.",
        "",
        "| run | graph | x real time (wall) | x real time per CPU second | CPU per step [us] | "
        "core closed loop [x real time] | ratio core/graph | recorded [msg/s] | load |",
        "|---|---|---|---|---|---|---|---|---|",
        *[f"| {r['repeat']} | {r['config']} | {r['speed']:.1f} | {r['cpu_speed']:.1f} | "
          f"{r['cpu'] / r['steps'] * 1e6:.0f} | {r['core']:.0f} | {r['core'] / r['speed']:.0f} | "
          f"{r['messages'] / r['wall']:.0f} | {r['load']:.1f} |" for r in rows],
        "",
        "Best wall-clock run: " + ", ".join(f"{c} {best[c]:.1f}x" for c in CONFIGS)
        + "; per CPU second: " + ", ".join(f"{c} {best_cpu[c]:.1f}x" for c in CONFIGS)
        + " (target >= 30x, goal 50x). Where the time goes and what was tried: "
        "docs/RECORDING.md, section Speed.",
    ])
    print(text)
    write_section("graph", text)


if __name__ == "__main__":
    main()
