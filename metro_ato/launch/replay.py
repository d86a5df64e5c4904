"""Replay a recording (`scripts/replay.py`), like `ros2 bag play --clock`, and `--rerun`.

Replay republishes the raw CDR of every recorded message (or of `--topics`) with the QoS the
recording offered (latched topics stay TRANSIENT_LOCAL), paced by log time at `--rate` (or
as fast as possible with `--max`). The recorded `/clock` is replayed with the rest; when it is
not selected, a `/clock` is published from the log times, as `ros2 bag play --clock` does.

`--rerun` feeds the recorded line data and reference profile into a live controller and plant
(any controller, delay and lag) and records a new run: controllers compared on one recorded
plan.
"""
from __future__ import annotations

import argparse
import time
from typing import Iterable

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from metro_ato.cli.common import float_in, int_in
from metro_ato.control.registry import CONTROLLERS
from metro_ato.errors import MetroAtoError
from metro_ato.launch.live_view import add_foxglove_options
from metro_ato.launch.options import domain_id
from metro_ato.nodes.qos import message_class
from metro_ato.recording import RecordingReader, replay_qos

LATCHED_INPUTS = ("line/description", "line/vehicle", "line/safety_limit", "plan/status",
                  "plan/profile")


def _rclpy_qos(spec) -> QoSProfile:
    return QoSProfile(
        reliability=(ReliabilityPolicy.RELIABLE if spec.reliability == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
        history=HistoryPolicy.KEEP_LAST, depth=max(1, spec.depth))


class Replayer(Node):
    """Publishes a recording's messages; `step()` sends what is due and returns False at the
    end. `pending` counts what is left."""

    def __init__(self, path: str, topics: Iterable[str] | None = None, rate: float | None = 1.0,
                 tap=None, clock: bool = True, **kwargs) -> None:
        """`tap(topic, cdr, log_time_ns)` is called with every message published; `clock`
        False publishes no /clock of its own (a rerun's plant keeps the clock)."""
        super().__init__("replayer", **kwargs)
        self.tap = tap
        if rate is not None and not rate > 0:
            raise MetroAtoError(f"replay rate {rate!r} is not allowed: expected a factor > 0 "
                                "(or --max)")
        self.reader = RecordingReader(path)
        summary = self.reader.summary()
        recorded = summary.topics
        wanted = set(recorded) if topics is None else set(topics)
        unknown = sorted(wanted - set(recorded))
        if unknown:
            raise MetroAtoError(f"{path}: topics {', '.join(unknown)} are not in the recording "
                                f"(it has {', '.join(sorted(recorded))})")
        self.warnings = list(self.reader.warnings)
        self.rate = rate
        self._pubs = {}
        for name in sorted(wanted):
            info = recorded[name]
            self._pubs[name] = self.create_publisher(
                message_class(info.type_name), name, _rclpy_qos(replay_qos(info.offered_qos)))
        self._own_clock = clock and "/clock" not in wanted
        if self._own_clock:
            self._clock_pub = self.create_publisher(ClockMsg, "/clock", 10)
        self._messages = iter(self.reader.messages(sorted(wanted), decode=False))
        self._next = next(self._messages, None)
        self._t0_log: int | None = None
        self._t0_wall = 0.0
        self.published = {name: 0 for name in wanted}

    @property
    def topics(self) -> list[str]:
        return list(self._pubs)

    def step(self, max_messages: int = 1) -> bool:
        """Publish up to `max_messages` due messages; False when the recording is exhausted."""
        for _ in range(max_messages):
            m = self._next
            if m is None:
                return False
            if self._t0_log is None:
                self._t0_log, self._t0_wall = m.log_time_ns, time.perf_counter()
            if self.rate is not None:
                due = self._t0_wall + (m.log_time_ns - self._t0_log) / 1e9 / self.rate
                if time.perf_counter() < due:
                    return True
            if self._own_clock:
                clock = ClockMsg()
                clock.clock.sec, clock.clock.nanosec = divmod(m.log_time_ns, 1_000_000_000)
                self._clock_pub.publish(clock)
            self._pubs[m.topic].publish(m.data)
            self.published[m.topic] += 1
            if self.tap is not None:
                self.tap(m.topic, m.data, m.log_time_ns)
            self._next = next(self._messages, None)
        return self._next is not None

    def wait_s(self) -> float:
        """Seconds until the next message is due (0 when it is due or at --max)."""
        m = self._next
        if m is None or self.rate is None or self._t0_log is None:
            return 0.0
        due = self._t0_wall + (m.log_time_ns - self._t0_log) / 1e9 / self.rate
        return max(0.0, due - time.perf_counter())


def build_parser() -> argparse.ArgumentParser:
    """The parser of `scripts/replay.py`."""
    p = argparse.ArgumentParser(prog="replay.py", description=__doc__.splitlines()[0])
    p.add_argument("recording", help="an MCAP file written by run_ato.py (or rosbag2)")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--rate", type=float_in(0.0, 1000.0, low_open=True), default=1.0,
                      help="speed factor (default 1.0)")
    pace.add_argument("--max", action="store_true", help="as fast as possible")
    p.add_argument("--topics", nargs="+", help="only these topics (absolute names)")
    p.add_argument("--domain-id", type=domain_id, default=None)
    p.add_argument("--wait-subscribers", type=int_in(0, 1000), default=0, metavar="N",
                   help="wait until N subscribers are matched on the first topic")
    rerun = p.add_argument_group("rerun: the recorded plan through a live controller and plant")
    rerun.add_argument("--rerun", action="store_true")
    rerun.add_argument("--out", default="out/rerun", help="output folder of the new run")
    rerun.add_argument("--overwrite", action="store_true")
    rerun.add_argument("--controller", choices=CONTROLLERS, default=None,
                       help="default: the recorded one")
    rerun.add_argument("--delay", type=float_in(0.0, 10.0), default=None, metavar="T_d",
                       help="transport delay [s] (default: the recorded one)")
    rerun.add_argument("--lag", type=float_in(0.0, 10.0, low_open=True), default=None,
                       metavar="tau", help="actuator lag [s] (default: the recorded one)")
    add_foxglove_options(p)
    return p


def _namespace_of(topics: Iterable[str]) -> str:
    for t in topics:
        if t.endswith("/train/state"):
            return t[: -len("/train/state")]
    return ""


def replay(args: argparse.Namespace, context, domain: int, view=None) -> int:
    """Republish a recording on `domain` (and serve it on the Foxglove `view`); the exit
    status."""
    from metro_ato.launch.live_view import wait_for_client
    from metro_ato.nodes.runtime import StopRequest
    replayer = Replayer(args.recording, args.topics, None if args.max else args.rate,
                        tap=None if view is None else view.forward, context=context)
    try:
        for w in replayer.warnings:
            print(f"warning: {w}")
        if args.wait_subscribers:
            first = replayer.topics[0]
            deadline = time.monotonic() + 30.0
            while replayer.count_subscribers(first) < args.wait_subscribers:
                if time.monotonic() > deadline:
                    raise MetroAtoError(f"no {args.wait_subscribers} subscribers on {first} "
                                        "after 30 s")
                time.sleep(0.05)
        if not wait_for_client(view, args):
            return 130
        print(f"replaying {args.recording} ({len(replayer.topics)} topics) at "
              f"{'max speed' if args.max else f'{args.rate:g}x'} on domain {domain}", flush=True)
        with StopRequest() as stop:
            while replayer.step(200) and not stop:
                time.sleep(min(replayer.wait_s(), 0.1))
        total = sum(replayer.published.values())
        print(f"published {total} messages" + (f"; stopped by {stop.signal_name}" if stop else ""))
        return 130 if stop else 0
    finally:
        if view is not None:
            view.close()
        replayer.destroy_node()


def rerun(args: argparse.Namespace, context, domain: int) -> int:
    """The recorded plan through a live controller and plant; the exit status."""
    from dataclasses import replace
    from pathlib import Path

    from metro_ato.analysis.recorded_run import load_recorded_run
    from metro_ato.launch.run import versions
    from metro_ato.launch.summary import finish_run
    from metro_ato.launch.run import warn_collision
    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.graph import GraphRun
    from metro_ato.nodes.runtime import StopRequest

    recorded = load_recorded_run(args.recording)
    if recorded.profile is None or recorded.line is None or recorded.vehicle is None:
        raise MetroAtoError(f"{args.recording}: no line, train or profile recorded: nothing to "
                            "rerun")
    control = recorded.control_status
    running = next((s for s in recorded.train_status if s.get("state") == "running"), {})
    namespace = _namespace_of(recorded.counts)
    scenario = replace(
        Scenario(), controller=args.controller or control.get("controller", "atsmc-dob"),
        delay_s=args.delay if args.delay is not None else running.get("delay_s", 0.8),
        lag_s=args.lag if args.lag is not None else running.get("lag_s", 0.2),
        dt_s=float(running.get("dt_s", control.get("dt_s", 0.01))),
        trip_time_s=float(recorded.plan_status.get("trip_time_s", recorded.profile.running_time_s)),
        method=recorded.plan_status.get("method", "recorded"), namespace=namespace,
        run_id=recorded.run_id)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mcap = out / "run.mcap"
    if mcap.exists():
        if not args.overwrite:
            raise MetroAtoError(f"{mcap} exists: pass --overwrite to replace it")
        mcap.unlink()
    inputs = [f"{namespace}/{t}" for t in LATCHED_INPUTS if f"{namespace}/{t}" in recorded.counts]
    graph = GraphRun(scenario, context, str(mcap),
                     nodes=("recorder", "tracking_controller", "train_plant"),
                     on_collision=warn_collision)
    info = {"mode": "rerun", "source": args.recording}
    try:
        feeder = Replayer(args.recording, inputs, rate=None, clock=False, context=context)
        graph.executor.add_node(feeder)
        while feeder.step(50):
            pass
        with StopRequest() as stop:
            info["outcome"] = graph.run_trip(stop=stop)
        plant = graph.nodes["train_plant"]
        if plant.times.trip_wall_s and plant.trips.trip is not None:
            info["trip_wall_s"] = plant.times.trip_wall_s
            info["real_time_factor"] = plant.trips.trip.k * plant.params.dt_s / info["trip_wall_s"]
        info["isolation"] = {"domain_id": domain, "namespace": namespace or "/",
                             "run_id": scenario.run_id,
                             "collisions": list(graph.launcher.collisions)}
    finally:
        graph.close()
    print(f"rerun of {args.recording} with {scenario.controller} (T_d {scenario.delay_s:g} s, "
          f"tau {scenario.lag_s:g} s)")
    args.no_plots = False
    return finish_run(scenario, args, info, mcap, out, versions())


def main(argv: list[str] | None = None) -> int:
    """Entry point of `scripts/replay.py`."""
    import os
    import sys

    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.launch.live_view import recording_topics, start_view
    from metro_ato.launch.run import choose_domain

    args = build_parser().parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    view = None
    try:   # before any node: a port in use is bad input
        if args.foxglove and args.rerun:
            raise MetroAtoError("--foxglove serves a replay; to watch a --rerun, run it and "
                                "replay its recording with --foxglove")
        if args.foxglove:
            view = start_view(args, *recording_topics(args.recording), paced=not args.max)
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.rerun:  # a run of its own: a domain of its own, as run_ato.py
        domain, _ = choose_domain(args.domain_id)
    else:  # a replay is there to be watched: the domain the user's tools are on
        domain = args.domain_id if args.domain_id is not None else int(
            os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        return rerun(args, context, domain) if args.rerun else replay(args, context, domain,
                                                                      view)
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if view is not None:
            view.close()
        if context.ok():
            rclpy.shutdown(context=context)
