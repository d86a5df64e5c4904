#!/usr/bin/env python3
"""A simulated service through one running node graph: trips of the default scenario repeated
until `--hours` of simulated time, recording on. Measures what a long run must not do: grow in
memory, lose records; and what it costs: MCAP bytes per simulated hour.

Writes its section of BENCHMARKS.md (`<!-- service:begin -->` ... `<!-- service:end -->`).
Usage: .venv/bin/python scripts/bench_service.py [--hours 1.0] [--domain-id 91]
       .venv/bin/python scripts/bench_service.py --line [...]   (a line service:
       scripts/bench_line_service.py, its own section)
"""
from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from benchmarks_md import write_section


def rss_kib() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def main() -> int:
    import sys
    if "--line" in sys.argv[1:]:   # round trips of a line service (bench_line_service.py)
        from bench_line_service import main as line_main
        return line_main([a for a in sys.argv[1:] if a != "--line"])
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hours", type=float, default=1.0, help="simulated hours (default 1)")
    p.add_argument("--domain-id", type=int, default=91)
    p.add_argument("--method", default="rr-abc")
    args = p.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.graph import GraphRun
    from metro_ato.recording.reader import RecordingReader

    context = Context()
    rclpy.init(context=context, domain_id=args.domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    mcap = Path(tempfile.mkdtemp()) / "service.mcap"
    graph = GraphRun(Scenario(method=args.method), context, str(mcap))
    rows, published, sim_s = [], {}, 0.0
    started = time.perf_counter()
    try:
        plant, controller = graph.nodes["train_plant"], graph.nodes["tracking_controller"]
        while sim_s < args.hours * 3600.0:
            outcome = graph.run_trip()
            steps = plant.trips.states_published
            sim_s += steps * plant.params.dt_s
            for topic in ("/train/state", "/clock"):
                published[topic] = published.get(topic, 0) + steps
            final = plant.trips.trip.states[-1]
            rows.append((plant.trips.count, outcome, sim_s, rss_kib(), final[1]))
            print(f"trip {plant.trips.count:3d} {outcome}: sim {sim_s:7.0f} s, "
                  f"RSS {rss_kib() / 1024:6.1f} MiB, stop at {final[1]:.3f} m")
        published["/train/command"] = controller.answered
        received = dict(graph.nodes["recorder"].received)
    finally:
        graph.close()
        rclpy.shutdown(context=context)
    wall = time.perf_counter() - started
    reader = RecordingReader(mcap)
    in_file: dict[str, int] = {}
    for m in reader.messages(decode=False):
        in_file[m.topic] = in_file.get(m.topic, 0) + 1
    size = mcap.stat().st_size
    hours = sim_s / 3600.0
    arrived = sum(r[1] == "arrived" for r in rows)
    rss = [r[3] for r in rows]
    half = len(rss) // 2
    growth = (rss[-1] - rss[half]) / max(1, len(rss) - 1 - half)  # KiB per trip, 2nd half
    lost = {t: published[t] - in_file.get(t, 0) for t in published}
    lines = [
        "## Service: repeated trips through one graph",
        "",
        f"`.venv/bin/python scripts/bench_service.py --hours {args.hours:g} --method {args.method}` on "
        f"{platform.machine()} / Python {platform.python_version()} (2 shared cores, load "
        f"{os.getloadavg()[0]:.1f}); default scenario ({args.method}, ATSMC+DOB, T_d 0.8 s, "
        "tau 0.2 s), recording on, lockstep. The plant starts the next trip on the same "
        "interval after each arrival; /clock runs on.",
        "",
        f"- {len(rows)} trips, {arrived} arrived, {sim_s:.0f} s simulated in {wall:.0f} s of "
        f"wall time ({sim_s / wall:.1f}x real time).",
        f"- Records: published vs in the MCAP: "
        + ", ".join(f"{t} {published[t]} / {in_file.get(t, 0)} (lost {lost[t]})"
                    for t in sorted(published))
        + f"; the recorder received {sum(received.values())} messages in all.",
        f"- MCAP: {size / 2**20:.1f} MiB for {hours:.2f} simulated hours = "
        f"{size / 2**20 / hours:.1f} MiB per simulated hour.",
        f"- Memory (RSS of the one process): {rss[0] / 1024:.1f} MiB after trip 1, "
        f"{rss[half] / 1024:.1f} MiB after trip {half + 1}, {rss[-1] / 1024:.1f} MiB after "
        f"trip {len(rss)}: {growth:+.0f} KiB per trip over the second half.",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("service", text)
    return 0 if arrived == len(rows) and not any(lost.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
