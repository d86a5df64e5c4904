#!/usr/bin/env python3
"""A long line service through the node graph: the line-service section of BENCHMARKS.md.

    .venv/bin/python scripts/bench_service.py --line                       # 2 round trips
    .venv/bin/python scripts/bench_service.py --line --trips 1 --to-stop 6 # a reduced soak

Round trips on ttobench:CN_Songjiazhuang_Yizhuang with ttobench:CN_Beijing_Subway (30 s dwell,
8 % supplement, 120 s layover), random dwell extensions of up to 30 s at 10 % of the
departures (seeded), one process, lockstep, recording. Reports the records lost (states
published by the plant against those in the MCAP, and every topic the recorder received
against what it wrote), whether every trip ended at its stations, the punctuality, the
re-plans and the resident memory (RSS, sampled every 5 s of wall time) growth per hour of
service time (least squares after the first journey).
"""
from __future__ import annotations

import argparse
import os
import threading
import time
from pathlib import Path

import numpy as np

from benchmarks_md import write_section  # noqa: E402  (scripts/ is on sys.path)

ROOT = Path(__file__).resolve().parents[1]


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trips", type=int, default=2, help="round trips (default 2)")
    p.add_argument("--from-stop", type=int, default=0)
    p.add_argument("--to-stop", type=int, default=13)
    p.add_argument("--share", type=float, default=0.1)
    p.add_argument("--max-extension", type=float, default=30.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--work", default=str(ROOT / "out" / "bench_service"))
    p.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    args = p.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.analysis.service_report import read_service, service_kpis
    from metro_ato.launch.isolation import release_domain_id, reserve_domain_id
    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.graph import GraphRun
    from metro_ato.nodes.identity import new_run_id

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    mcap = work / "run.mcap"
    if mcap.exists():
        mcap.unlink()
    scenario = Scenario(line_file="ttobench:CN_Songjiazhuang_Yizhuang",
                        train_file="ttobench:CN_Beijing_Subway", service=True,
                        from_stop=args.from_stop, to_stop=args.to_stop, round_trip=True,
                        trips=args.trips, random_extension_share=args.share,
                        random_extension_max_s=args.max_extension, seed=args.seed,
                        run_id=new_run_id())
    domain = reserve_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    samples: list[tuple[float, float]] = []   # (service time [s], RSS [MB])
    stop = threading.Event()
    load = os.getloadavg()
    graph = GraphRun(scenario, context, str(mcap), clock_from_recorder=True)  # as run_ato.py
    plant = graph.nodes["train_plant"]

    def sample() -> None:
        while not stop.wait(5.0):
            trip = plant.trips.trip
            if trip is not None and hasattr(trip, "service_time_s"):
                samples.append((trip.service_time_s, rss_mb()))

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    start = time.perf_counter()
    try:
        outcome = graph.run_trip(trip_timeout_s=36000.0)
        wall = time.perf_counter() - start
        planning_wall = plant.times.wall_departed_s - start       # the whole service is planned first
        trip_wall = plant.times.wall_finished_s - plant.times.wall_departed_s
        trip_cpu = plant.times.cpu_finished_s - plant.times.cpu_departed_s
        published = plant.trips.trip.steps + 1
        service_s = plant.trips.trip.service_time_s
        recorder = graph.nodes["recorder"]
        received = dict(recorder.received)
    finally:
        stop.set()
        graph.close()
        rclpy.shutdown(context=context)
        release_domain_id(domain)
    from metro_ato.recording.reader import RecordingReader
    written = RecordingReader(str(mcap)).summary().counts
    rec = read_service(str(mcap))
    k = service_kpis(rec)
    lost_states = published - k["states_recorded"]
    stations = [s for s in k["stations"] if "arrival_deviation_s" in s]
    at_stations = len(stations) == k["legs"] and k["max_stop_error_m"] < 0.1
    t = np.array([s[0] for s in samples])
    m = np.array([s[1] for s in samples])
    first_journey_s = rec.journey[rec.journey[:, 1] == 0][-1, 6]
    late = t > first_journey_s
    growth = (float(np.polyfit(t[late] / 3600.0, m[late], 1)[0]) if late.sum() >= 3
              else float("nan"))
    extended = sum(1 for e in rec.events if e.get("event") == "dwell-extended")
    md = ["## A long line service through the node graph (`scripts/bench_service.py --line`)",
          "", f"Command: `.venv/bin/python scripts/bench_service.py --line --trips {args.trips} "
          f"--from-stop {args.from_stop} --to-stop {args.to_stop}` on "
          f"{time.strftime('%Y-%m-%d')}: {args.trips} round trip(s) of stops "
          f"{args.from_stop}..{args.to_stop}, ttobench:CN_Songjiazhuang_Yizhuang with "
          "ttobench:CN_Beijing_Subway, 30 s dwell, 8 % supplement, 120 s layover, random dwell "
          f"extensions up to {args.max_extension:g} s at {100 * args.share:g} % of the "
          f"departures (seed {args.seed}), one process, lockstep, recording. Load average "
          f"{load[0]:.1f} at the start (2 cores shared).", "",
          "| figure | value |", "|---|---|",
          f"| outcome | {outcome} |",
          f"| service time | {service_s / 3600:.2f} h ({len(stations)} of {k['legs']} legs, "
          f"{extended} dwell extensions) |",
          f"| wall time: planning before the departure, the service | {planning_wall:.0f} s, "
          f"{trip_wall:.0f} s (of {wall:.0f} s) |",
          f"| real-time factor of the service: wall, per process CPU second | "
          f"{service_s / trip_wall:.1f}x, {service_s / trip_cpu:.1f}x |",
          f"| train/state published / recorded (lost) | {published} / {k['states_recorded']} "
          f"({lost_states}) |",
          f"| messages the recorder received / in the MCAP | {sum(received.values())} / "
          f"{sum(written.values())} |",
          f"| every trip ended at its stations (stop error < 0.1 m) | "
          f"{'yes' if at_stations else 'no'} (max {k['max_stop_error_m'] * 1e3:.1f} mm) |",
          f"| punctuality (arrivals within +-5 s) | {k['punctuality_pct']:.1f} % |",
          f"| max arrival deviation, terminus deviation | {k['max_arrival_deviation_s']:.2f} s,"
          f" {k['terminus_deviation_s']:+.2f} s |",
          f"| energy driven / planned | {k['energy_kJ']:.0f} / {k['planned_energy_kJ']:.0f} kJ "
          f"({k['energy_vs_plan_pct']:+.2f} %) |",
          f"| re-plans (failed), latency median / max | {k['replans']} ({k['replans_failed']})"
          f", {k['replan_latency_median_s'] or 0:.2f} / {k['replan_latency_max_s'] or 0:.2f} "
          "s wall |",
          f"| RSS start / end, growth after the first journey | {m[0]:.0f} / {m[-1]:.0f} MB, "
          f"{growth:+.1f} MB per service hour |" if len(m) else "| RSS | no samples |"]
    print("\n".join(md))
    write_section("line-service", "\n".join(md), Path(args.out))
    return 0 if outcome == "arrived" and lost_states == 0 and at_stations else 1


if __name__ == "__main__":
    raise SystemExit(main())
