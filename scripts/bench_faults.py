#!/usr/bin/env python3
"""The default trip through the node graph, clean and under injected faults: what each fault
costs in the Table 9 KPIs, and that no record is lost. Faults: message loss and delay spikes
on train/state and train/command (seeded, receiver side, `metro_ato/nodes/faults.py`), and the
controller process SIGKILLed mid-trip and restarted (lockstep and --rate 5).

Writes its section of RELIABILITY.md (`<!-- faults:begin -->` ... `<!-- faults:end -->`).
Usage: .venv/bin/python scripts/bench_faults.py [--method rr-abc] [--domain-id 92]
"""
from __future__ import annotations

import argparse
import os
import signal
import tempfile
import time
from pathlib import Path

from benchmarks_md import write_section

REPO = Path(__file__).resolve().parents[1]
RELIABILITY = REPO / "RELIABILITY.md"

CASES = {
    "clean": {},
    "5 % loss": dict(state_drop_rate=0.05, command_drop_rate=0.05),
    "5 % loss + 0.25 s spikes": dict(state_drop_rate=0.05, command_drop_rate=0.05,
                                     state_spike_rate=0.001, command_spike_rate=0.001,
                                     state_spike_s=0.25, command_spike_s=0.25),
    "0.5 s spikes (> watchdog hold)": dict(state_spike_rate=0.0005, command_spike_rate=0.0005,
                                           state_spike_s=0.5, command_spike_s=0.5),
}


def _kill_controller_mid_trip(graph, params_file: Path, domain: int, at_step: int,
                              log_dir: Path) -> None:
    from metro_ato.launch.processes import start_node

    first = start_node("tracking_controller", params_file, domain, log_dir / "controller1.log")
    launcher, plant = graph.launcher, graph.nodes["train_plant"]
    graph.spin_until(lambda: launcher.count_publishers("/train/command") == 1
                     and launcher.count_subscribers("/train/state") == 2, 30)
    graph.wait_until_matched()
    launcher.depart()
    graph.spin_until(lambda: plant.trips.trip is not None and plant.trips.trip.k >= at_step, 300)
    first.send_signal(signal.SIGKILL)
    first.wait()
    second = start_node("tracking_controller", params_file, domain,
                        log_dir / "controller2.log")
    try:
        graph.spin_until(lambda: plant.trips.finished, 600)
        graph.drain()
    finally:
        second.send_signal(signal.SIGINT)
        second.wait(20)


def run_case(name: str, scenario, domain: int) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.analysis.recorded_run import load_recorded_run
    from metro_ato.analysis.report import tracking_result
    from metro_ato.launch.processes import write_params_file
    from metro_ato.nodes.graph import GraphRun

    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    folder = Path(tempfile.mkdtemp())
    mcap = folder / "run.mcap"
    kill = name.startswith("controller")
    nodes = ("recorder", "line_data_server", "profile_planner", "train_plant") if kill else None
    graph = GraphRun(scenario, context, str(mcap), nodes=nodes)
    try:
        plant = graph.nodes["train_plant"]
        if kill:
            _kill_controller_mid_trip(graph, write_params_file(scenario, None,
                                                               folder / "params.yaml"),
                                      domain, at_step=4000, log_dir=folder)
            outcome = plant.trips.outcome
        else:
            outcome = graph.run_trip()
        published = plant.trips.states_published
        injected = {"commands": plant._command_faults, "states":
                    getattr(graph.nodes.get("tracking_controller"), "_state_faults", None)}
        injected = {k: (f.counts()["lost"], f.counts()["spikes"]) if f is not None else (0, 0)
                    for k, f in injected.items()}
    finally:
        graph.close()
        rclpy.shutdown(context=context)
    run = load_recorded_run(str(mcap))
    k = tracking_result(run).kpis
    events: dict[str, int] = {}
    for e in run.events:
        events[e["event"]] = events.get(e["event"], 0) + 1
    return {"case": name, "outcome": outcome, "arrival_s": k.arrival_time_error_s,
            "stop_m": k.stop_error_m, "speed_mps": k.avg_speed_error_mps,
            "max_speed_mps": k.max_speed_error_mps, "energy_kJ": k.energy_kJ,
            "margin_mps": k.min_safety_margin_mps,
            "lost": published - run.counts.get("/train/state", 0), "events": events,
            "injected": injected}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--method", default="rr-abc")
    p.add_argument("--domain-id", type=int, default=92)
    args = p.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("RCUTILS_LOGGING_SEVERITY_THRESHOLD", "ERROR")
    from metro_ato.launch.scenario import Scenario

    rows = []
    cases = {**CASES, "controller SIGKILLed at 40 s, restarted": {},
             # max_overrun_s 300: the delay is reported, not cut off at the default 60 s
             "controller SIGKILLed at 40 s, restarted, --rate 5": {"rate": 5.0,
                                                                  "max_overrun_s": 300.0}}
    for name, faults in cases.items():
        started = time.perf_counter()
        rows.append(run_case(name, Scenario(method=args.method, **faults), args.domain_id))
        r = rows[-1]
        print(f"{name}: {r['outcome']}, stop {r['stop_m']:+.3f} m, arrival "
              f"{r['arrival_s']:+.2f} s ({time.perf_counter() - started:.0f} s)")
    clean = rows[0]["energy_kJ"]
    lines = [
        "## Faults injected into the running graph: their cost in the KPIs",
        "",
        f"`.venv/bin/python scripts/bench_faults.py --method {args.method}` (Qingdao, 147 s, "
        "ATSMC+DOB, T_d 0.8 s, tau 0.2 s, lockstep unless --rate is named, recording on; load "
        f"{os.getloadavg()[0]:.1f}). Loss and spikes are seeded (fault_seed 7): the same "
        "command gives the same figures. Dropped = messages the receiver treated as lost (a "
        "lost command is replaced by the previous one, a lost state by the previous "
        "measurement: at 10 ms that changes the KPIs in the fourth digit). Arrival error > 0 "
        "is early; stop error > 0 overshoot; lost = train/state messages published minus "
        "recorded.",
        "",
        "| case | states / commands dropped (spikes) | outcome | arrival error [s] | "
        "stop error [m] | avg speed error [m/s] | max speed error [m/s] | energy vs clean [%] | "
        "min margin to safety limit [m/s] | lost | events |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        events = ", ".join(f"{k} x{v}" for k, v in sorted(r["events"].items())) or "none"
        (ls, ss), (lc, sc) = r["injected"]["states"], r["injected"]["commands"]
        lines.append(
            f"| {r['case']} | {ls} ({ss}) / {lc} ({sc}) | {r['outcome']} | {r['arrival_s']:+.2f} | {r['stop_m']:+.3f} | "
            f"{r['speed_mps']:.4f} | {r['max_speed_mps']:.3f} | "
            f"{100 * (r['energy_kJ'] / clean - 1):+.2f} | {r['margin_mps']:+.3f} | "
            f"{r['lost']} | {events} |")
    text = "\n".join(lines)
    print(text)
    write_section("faults", text, path=RELIABILITY)
    return 0 if all(r["outcome"] == "arrived" and r["lost"] == 0 for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
