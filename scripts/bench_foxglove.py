#!/usr/bin/env python3
"""What the live Foxglove view costs a lockstep trip through the one-process graph.

Each repeat runs the trip once per configuration, interleaved (the machine is shared, its load
drifts): *no view* (the graph as run_ato.py builds it), *view, no client* (`--foxglove`, nobody
connected), *view, layout client* (one client in another process subscribed to the topics of
the shipped layout, reading everything), *view, every channel* (a client subscribed to every
advertised channel), *view, layout client, every step* and *200 Hz* (the layout client,
`--foxglove-max-hz 0` or 200; the others serve the lockstep default, 50 steps per wall second),
and
*bridge node* (the view fed by `FoxgloveBridge`, a node with readers of its own, instead of the
recorder tap; with the layout client). Figures: the CPU time of the
spinning thread per plant step (`time.thread_time`, as scripts/bench_graph.py measures it: on
this shared machine the wall clock also counts the time other processes held the CPU), the
process's CPU time per step (the SDK's sending threads included), the wall-clock real-time
factor, and the frames the client received. Every trip's KPIs are checked against the first
(no view) trip: the view must change nothing.

Writes its section of BENCHMARKS.md (between `<!-- foxglove:begin -->` and
`<!-- foxglove:end -->`) and prints it. Usage:
.venv/bin/python scripts/bench_foxglove.py [--repeat N] [--method M]
A client alone: .venv/bin/python scripts/bench_foxglove.py --client URL TOPIC... (prints the
number of message frames it got when the server closes).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import metro_ato
from bench_graph import _stamp_cpu_time
from benchmarks_md import write_section

CONFIGS = ("no view", "view, no client", "view, layout client", "view, layout client, 200 Hz",
           "view, layout client, every step", "view, every channel", "bridge node")
KPIS = ("energy_kJ", "avg_speed_error_mps", "max_speed_error_mps", "stop_error_m",
        "avg_jerk_mps3", "arrival_time_error_s")


def client_main(url: str, topics: list[str]) -> None:
    """Subscribe to `topics` ('*': all) and read until the server closes; print the count."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.view.ws_client import FoxgloveTestClient
    client = FoxgloveTestClient(url)
    client.subscribe(list(client.channels) if topics == ["*"] else topics)
    print("subscribed", flush=True)
    received = client.collect(timeout_s=3600)
    print(sum(len(v) for v in received.messages.values()), flush=True)


def _stamp_process_time():
    """Add the process's CPU time to the stamps bench_graph puts on the plant."""
    from metro_ato.nodes.plant_node import TrainPlantNode

    depart, finish = TrainPlantNode._maybe_depart, TrainPlantNode._finish

    def stamped_depart(self):
        was_departed = self.trips.departed
        depart(self)
        if self.trips.departed and not was_departed:
            self.process_departed_s = time.process_time()

    def stamped_finish(self, *args, **kwargs):
        self.process_finished_s = time.process_time()
        finish(self, *args, **kwargs)

    TrainPlantNode._maybe_depart, TrainPlantNode._finish = stamped_depart, stamped_finish


def trip(config: str, scenario, domain: int) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.analysis.recorded_run import load_recorded_run
    from metro_ato.analysis.report import tracking_result
    from metro_ato.launch.live_view import contract_topics, default_max_step_hz
    from metro_ato.nodes.foxglove_bridge import FoxgloveBridge, tap_recorder
    from metro_ato.nodes.graph import GraphRun
    from metro_ato.view.layout import panels
    from metro_ato.view.server import FoxgloveView

    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    mcap = Path(tempfile.mkdtemp()) / "run.mcap"
    view = client = bridge = None
    if config != "no view":
        view = FoxgloveView(contract_topics(""), port=0, max_step_hz=0.0 if config.endswith(
            "every step") else 200.0 if config.endswith("200 Hz") else default_max_step_hz(False))
    if config not in ("no view", "view, no client"):
        topics = ["*"] if config == "view, every channel" else sorted(
            set().union(*(p.topics for p in panels())))
        client = subprocess.Popen([sys.executable, __file__, "--client", view.url, *topics],
                                  stdout=subprocess.PIPE, text=True)
        assert client.stdout.readline().strip() == "subscribed"
    graph = GraphRun(scenario, context, str(mcap))
    try:
        if config == "bridge node":
            bridge = FoxgloveBridge(view, scenario.run_id, context=context)
            graph.executor.add_node(bridge)
        elif view is not None:
            tap_recorder(graph.nodes["recorder"], view)
        outcome = graph.run_trip()
        plant = graph.nodes["train_plant"]
        steps = plant.trips.trip.k + plant.trips.trip.lead_steps
        row = {"config": config, "outcome": outcome,
               "speed": plant.trips.trip.k * plant.params.dt_s /
               (plant.times.wall_finished_s - plant.times.wall_departed_s),
               "cpu_us": (plant.thread_finished_s - plant.thread_departed_s) / steps * 1e6,
               "process_us": (plant.process_finished_s - plant.process_departed_s) / steps * 1e6,
               "load": os.getloadavg()[0]}
    finally:
        graph.close()
        if bridge is not None:
            bridge.destroy_node()
        rclpy.shutdown(context=context)
        if view is not None:
            view.close()
    row["frames"] = int(client.communicate(timeout=60)[0].strip()) if client else 0
    row["mcap"] = mcap
    row["view_failure"] = view.failure if view else None
    row["kpis"] = {k: tracking_result(load_recorded_run(str(mcap))).summary()[k] for k in KPIS}
    return row


def isolated(mcap: Path) -> dict[str, float]:
    """The view's own work per plant step, outside the graph: every message of a recorded trip
    through `forward`, with nobody subscribed, and with the layout client subscribed and every
    step served (the loop outruns the client, whose queue drops the oldest: the sending work
    is all done all the same). CPU time of this thread per step [us]."""
    from metro_ato.launch.live_view import contract_topics
    from metro_ato.recording import RecordingReader
    from metro_ato.view.layout import panels
    from metro_ato.view.server import FoxgloveView

    messages = [(m.topic, m.data, m.log_time_ns)
                for m in RecordingReader(mcap).messages(decode=False)]
    steps = sum(1 for topic, _, _ in messages if topic == "/train/state")
    out = {}
    for name in ("no client", "every step served"):
        view = FoxgloveView(contract_topics(""), port=0, max_step_hz=0.0)
        client = None
        if name != "no client":
            topics = sorted(set().union(*(p.topics for p in panels())))
            client = subprocess.Popen([sys.executable, __file__, "--client", view.url,
                                       *topics], stdout=subprocess.PIPE, text=True)
            assert client.stdout.readline().strip() == "subscribed"
        forward, start = view.forward, time.thread_time()
        for message in messages:
            forward(*message)
        out[name] = (time.thread_time() - start) / steps * 1e6
        view.close()
        if client is not None:
            client.communicate(timeout=60)
    return out


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--client":
        client_main(sys.argv[2], sys.argv[3:])
        return
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--method", default="rr-abc")
    args = p.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from dataclasses import replace

    from metro_ato.launch.isolation import release_domain_id, reserve_domain_id
    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.identity import new_run_id
    _stamp_cpu_time()
    _stamp_process_time()
    started, load_start = time.perf_counter(), os.getloadavg()[0]
    domain = reserve_domain_id()
    rows = []
    for i in range(args.repeat):
        for config in CONFIGS:
            scenario = replace(Scenario(), method=args.method, run_id=new_run_id())
            row = {"repeat": i + 1, **trip(config, scenario, domain)}
            rows.append(row)
            print(f"run {i + 1} {config}: {row['speed']:.1f}x real time, {row['cpu_us']:.0f} us "
                  f"CPU per step ({row['process_us']:.0f} process), {row['frames']} frames, "
                  f"{row['outcome']}, load {row['load']:.1f}", flush=True)
    release_domain_id(domain)
    from metro_ato.launch.live_view import default_max_step_hz
    alone = isolated(rows[0]["mcap"])
    served_hz = default_max_step_hz(False)
    steps_per_s = statistics.median(r["speed"] for r in rows if r["config"] == "no view") * 100
    amortized = alone["no client"] + (alone["every step served"] - alone["no client"]) * min(
        1.0, served_hz / steps_per_s)
    reference = rows[0]["kpis"]
    changed = [f"run {r['repeat']} {r['config']}" for r in rows if r["kpis"] != reference]
    failures = [r["view_failure"] for r in rows if r["view_failure"]]
    median = {c: {k: statistics.median(r[k] for r in rows if r["config"] == c)
                  for k in ("cpu_us", "process_us", "speed")} for c in CONFIGS}
    base = median["no view"]

    met = median["view, layout client"]["cpu_us"] <= 1.1 * base["cpu_us"]
    verdict = "met" if met else "not met"

    def spread(config: str) -> str:
        values = [r["cpu_us"] for r in rows if r["config"] == config]
        return f"{min(values):.0f}-{max(values):.0f} us"

    def cost(config: str, key: str) -> str:
        return f"{(median[config][key] / base[key] - 1) * 100:+.1f} %"

    text = "\n".join([
        "## Live view (Foxglove WebSocket)",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {platform.machine()}, Python "
        f"{platform.python_version()}, 2 cores shared with other jobs (load average "
        f"{load_start:.1f} at the start, per run below), with "
        f"`.venv/bin/python scripts/bench_foxglove.py --repeat {args.repeat} --method "
        f"{args.method}` ({time.perf_counter() - started:.0f} s). Default scenario but the "
        f"{args.method} plan, one process, events executor, lockstep, 10 ms step, recording "
        f"on, the trip only. Core: {metro_ato.BUILD}. The client is another process "
        "(scripts/bench_foxglove.py --client) that reads every frame; *layout client*: "
        "subscribed to the topics of msg_config/foxglove_layout.json, as Foxglove with that "
        "layout is; *every channel*: to all of them; *every step*, *200 Hz*: "
        "`--foxglove-max-hz 0` or `200` (the others serve the lockstep default: at most "
        f"{default_max_step_hz(False):g} plant steps per wall second); *bridge node*: "
        "the view fed by `FoxgloveBridge` (readers of its own) instead of the recorder tap, "
        "with the layout client. CPU = CPU time of the spinning thread per plant step (what "
        "limits the lockstep speed); process = the whole process's CPU time per step, the "
        "SDK's threads included.",
        "",
        "| run | configuration | x real time (wall) | CPU per step [us] | process CPU per step "
        "[us] | frames to the client | load |",
        "|---|---|---|---|---|---|---|",
        *[f"| {r['repeat']} | {r['config']} | {r['speed']:.1f} | {r['cpu_us']:.0f} | "
          f"{r['process_us']:.0f} | {r['frames']} | {r['load']:.1f} |" for r in rows],
        "",
        "Medians: " + "; ".join(
            f"{c}: {median[c]['cpu_us']:.0f} us ({cost(c, 'cpu_us')}), process "
            f"{median[c]['process_us']:.0f} us ({cost(c, 'process_us')}), "
            f"{median[c]['speed']:.1f}x wall ({cost(c, 'speed')})" for c in CONFIGS) + ".",
        "",
        f"The view's own work, outside the graph (every message of the first trip through "
        f"`FoxgloveView.forward` in a loop): {alone['no client']:.1f} us per step with nobody "
        f"subscribed, {alone['every step served']:.1f} us per step when every step is served "
        f"to the layout client; at {served_hz:g} steps per wall second (the lockstep "
        f"default) of a "
        f"{steps_per_s / 100:.0f}x trip that is {amortized:.1f} us per step, "
        f"{amortized / base['cpu_us'] * 100:.1f} % of the no-view step. In the graph the same "
        "work costs more (its code and data leave the caches between two steps), and a "
        "client process and the SDK's sending threads take CPU time of their own on this "
        "2-core machine.",
        "",
        "Target: the view with one client costs at most 10 % of the lockstep real-time factor, "
        "i.e. at most 10 % more CPU per step of the spinning thread. With the layout client "
        f"and the defaults, the median here is {cost('view, layout client', 'cpu_us')} "
        f"({verdict}); the same configuration's runs spread over {spread('no view')} (no view) and "
        f"{spread('view, layout client')} (layout client) on this shared machine, so one "
        "bench resolves the target only roughly. KPIs of every trip equal the first trip's: "
        + ("yes" if not changed else "NO: " + ", ".join(changed))
        + "; view failures: " + (", ".join(failures) if failures else "none") + ".",
    ])
    print(text)
    write_section("foxglove", text)
    (Path(tempfile.gettempdir()) / "bench_foxglove.json").write_text(
        json.dumps(rows, indent=1, default=str))


if __name__ == "__main__":
    main()
