"""One trip through the node graph: set up, run, shut down, report (`scripts/run_ato.py`).

Isolation: a run takes a ROS domain id of its own, reserved on this machine
(`launch/isolation.py`), so concurrent runs never hear each other; and a random run id that
every message carries, so that a run forced onto another's domain and namespace
(`--domain-id`, `--namespace`) ignores the other's messages and says so at once, on the console
and in `summary.json` (`isolation.collisions`). Discovery stays on localhost.

Exit status: 0 the train arrived; 1 the run failed (planning failed, no arrival, a node
died); 2 bad input (arguments, files, a trip time below the minimum); 130 interrupted. On
Ctrl-C or SIGTERM the recording is finished before the process exits.
"""
from __future__ import annotations

import json
import os
import platform
import signal
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from metro_ato import __version__
from metro_ato.errors import MetroAtoError
from metro_ato.launch.isolation import reserve_domain_id, try_reserve_domain_id
from metro_ato.launch.summary import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, finish_run


class Interrupted(Exception):
    """SIGTERM, raised in the main thread to stop the run cleanly."""
    pass


def _raise_interrupted(signum, _frame):
    raise Interrupted(signal.Signals(signum).name)


def versions() -> dict[str, str]:
    """The versions of the software a run used, for summary.json."""
    out = {"metro_ato": __version__, "python": platform.python_version()}
    for dist in ("rclpy", "ros-kilted-rclpy", "numpy", "scipy", "mcap", "mcap-ros2-support"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    return out


def precheck(scenario) -> float:
    """Load the data and check the trip time before any node starts: a clear error now."""
    from metro_ato.io import load_interval, load_line, load_train
    from metro_ato.planning.problem import PlanningProblem
    if scenario.service:   # the stops of a line service; the planner checks the timetable
        line = load_line(scenario.line_file or None)
        load_train(scenario.train_file or None)
        n = len(line.stations)
        last = n - 1 if scenario.to_stop < 0 else scenario.to_stop
        if not 0 <= scenario.from_stop < last < n:
            raise MetroAtoError(f"--from-stop {scenario.from_stop} --to-stop {last} is not "
                                f"allowed on {line.name}: expected stops 0 <= from < to <= "
                                f"{n - 1}")
        if not scenario.journey_file:
            from metro_ato.service.extensions import check_extensions, parse_extensions
            departures = (last - scenario.from_stop) * scenario.trips * (
                2 if scenario.round_trip else 1)
            check_extensions(parse_extensions(scenario.dwell_extensions, "--dwell-extension"),
                             departures)
        return line.length_m
    line = load_interval(scenario.line_file or None, scenario.from_stop,
                         None if scenario.to_stop < 0 else scenario.to_stop)
    vehicle = load_train(scenario.train_file or None,
                         regenerative_braking=scenario.regenerative_braking)
    problem = PlanningProblem(vehicle, line, scenario.trip_time_s,
                              speed_limit=scenario.speed_limit,
                              traction_share=scenario.traction_share,
                              braking_share=scenario.braking_share,
                              speed_margin_mps=scenario.speed_margin_mps)
    problem.check_trip_time()
    return line.length_m


def warn_collision(message: str) -> None:
    """Print a collision with another run at once, on stderr."""
    print(f"warning: {message}", file=sys.stderr, flush=True)


def choose_domain(requested: int | None) -> tuple[int, str | None]:
    """(domain id, a warning or None): the requested one, or a free one reserved for the run."""
    if requested is None:
        return reserve_domain_id(), None
    if try_reserve_domain_id(requested):
        return requested, None
    return requested, (f"domain {requested} is held by another metro_ato run on this machine: "
                       "with the same namespace its messages reach this run; they are ignored "
                       "and reported")


def _progress_printer(graph):
    def show(plan: dict, train: dict) -> None:
        plant = graph.nodes.get("train_plant")
        trip = None if plant is None else plant.trips.trip
        if train.get("state") == "running" and trip is not None:
            st = trip.plant.state
            print(f"  running  t = {trip.k * plant.params.dt_s:7.1f} s  s = "
                  f"{st.s_m:7.1f} m  v = {st.v_mps * 3.6:5.1f} km/h", flush=True)
        elif plan:
            print(f"  planner  {plan.get('state')}: {plan.get('message', '')}", flush=True)
    return show


def run_in_process(scenario, mcap: Path, domain: int, executor: str,
                   view=None) -> dict[str, Any]:
    """Every node in this process on one executor (the `view` taps the recorder); what the
    run did."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.nodes.graph import GraphRun
    from metro_ato.nodes.runtime import StopRequest

    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    graph = None
    info: dict[str, Any] = {"mode": "one process", "executor": executor}
    started_wall_s = time.perf_counter()
    try:
        # One /clock reader: the recorder's subscription drives the nodes' sim clocks.
        graph = GraphRun(scenario, context, str(mcap), executor_kind=executor,
                         clock_from_recorder=True, on_collision=warn_collision)
        if view is not None:
            from metro_ato.nodes.foxglove_bridge import tap_recorder
            tap_recorder(graph.nodes["recorder"], view)
        with StopRequest() as stop:
            info["outcome"] = graph.run_trip(progress=_progress_printer(graph), stop=stop)
            if stop:
                info["message"] = f"stopped by {stop.signal_name}"
        plant = graph.nodes["train_plant"]
        trip_wall = plant.times.trip_wall_s
        if trip_wall and plant.trips.trip is not None:
            info["trip_wall_s"] = trip_wall
            steps = plant.trips.trip.steps
            info["real_time_factor"] = steps * plant.params.dt_s / trip_wall
            # the process's CPU time over the trip: what the run costs on a loaded machine
            info["trip_cpu_s"] = plant.times.cpu_finished_s - plant.times.cpu_departed_s
            info["real_time_per_cpu_s"] = steps * plant.params.dt_s / max(info["trip_cpu_s"],
                                                                          1e-9)
            info["before_departure_wall_s"] = plant.times.wall_departed_s - started_wall_s
            info["published"] = {"train/state": steps + 1}
        recorder = graph.nodes["recorder"]
        info["recorded"] = dict(recorder.received)
        info["foreign_not_recorded"] = {k: v for k, v in recorder.foreign.items() if v}
        info["plan"] = graph.launcher.plan_status
        info["collisions"] = list(graph.launcher.collisions)
    except (Interrupted, KeyboardInterrupt) as exc:
        info["outcome"] = "interrupted"
        info["message"] = str(exc) or "SIGINT"
    finally:
        if graph is not None:
            graph.close()   # finishes the MCAP first
        if context.ok():
            rclpy.shutdown(context=context)
    return info


def run_processes(scenario, mcap: Path, domain: int, out: Path, view=None) -> dict[str, Any]:
    """Every node in its own process, watched from here (and the `view`'s bridge node); what
    the run did."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.launch.processes import (
        dead_children,
        start_nodes,
        stop_nodes,
        write_params_file,
    )
    from metro_ato.nodes.launcher import Launcher
    from metro_ato.nodes.runtime import StopRequest, make_executor, spin_until

    params = write_params_file(scenario, str(mcap), out / "params.yaml")
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    info: dict[str, Any] = {"mode": "processes", "params_file": str(params)}
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    children = {}
    launcher = executor = bridge = None
    try:
        launcher = Launcher(scenario.run_id, warn_collision, context=context,
                            namespace=scenario.namespace or "/",
                            parameter_overrides=[Parameter("use_sim_time", value=True)])
        executor = make_executor("events", context)
        executor.add_node(launcher)
        if view is not None:
            from metro_ato.nodes.foxglove_bridge import FoxgloveBridge
            bridge = FoxgloveBridge(view, scenario.run_id, context=context,
                                    namespace=scenario.namespace or "/")
            executor.add_node(bridge)
        children = start_nodes(scenario, str(mcap), params, domain, logs)
        expected = set(children)
        ok = spin_until(executor, lambda: not launcher.unmatched(expected) or
                        bool(dead_children(children)), 60.0, context)
        if not ok or dead_children(children):
            missing = "; ".join(launcher.unmatched(expected) + dead_children(children))
            raise MetroAtoError(f"the graph did not connect: {missing} (logs in {logs})")
        for message in launcher.foreign_publishers(expected):
            launcher.collision(message)
        launcher.depart()
        start = time.perf_counter()
        with StopRequest() as stop:
            spin_until(executor, lambda: launcher.finished.done() or bool(
                dead_children(children)) or bool(stop), 4000.0, context, 0.25)
        if stop:
            info["outcome"], info["message"] = "interrupted", f"stopped by {stop.signal_name}"
        else:
            info["outcome"] = (launcher.finished.result() if launcher.finished.done()
                               else "node died: " + ", ".join(dead_children(children)))
        info["wall_s"] = time.perf_counter() - start
        info["plan"] = launcher.plan_status
        info["collisions"] = list(launcher.collisions)
    except (Interrupted, KeyboardInterrupt) as exc:
        info["outcome"] = "interrupted"
        info["message"] = str(exc) or "SIGINT"
    finally:
        info["exit_codes"] = stop_nodes(children)
        if executor is not None:
            executor.shutdown()
        if launcher is not None:
            launcher.destroy_node()
        if bridge is not None:
            bridge.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
    return info


def main(argv: list[str] | None = None) -> int:
    """Entry point of `scripts/run_ato.py`; the exit status."""
    from metro_ato.launch.live_view import contract_topics, start_view, view_summary, \
        wait_for_client
    from metro_ato.launch.options import build_parser, scenario_from
    from metro_ato.nodes.identity import new_run_id

    args = build_parser().parse_args(argv)
    scenario = scenario_from(args, run_id=new_run_id())
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    out = Path(args.out)
    mcap = out / "run.mcap"
    try:
        out.mkdir(parents=True, exist_ok=True)
        if mcap.exists():
            if not args.overwrite:
                raise MetroAtoError(f"{mcap} exists: pass --overwrite to replace it, or choose "
                                    "another --out")
            mcap.unlink()
        precheck(scenario)
        view = start_view(args, contract_topics(scenario.namespace), scenario.namespace,
                          paced=scenario.rate > 0)
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"error: {out}: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        domain, shared = choose_domain(args.domain_id)
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        if view is not None:
            view.close()
        return EXIT_FAILED
    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    last = "the last" if scenario.to_stop < 0 else scenario.to_stop
    stops = (f"journey {os.path.basename(scenario.journey_file)}" if scenario.journey_file
             else f"stops {scenario.from_stop}..{last}")
    what = (f"line service over {stops}"
            + (" and back" if scenario.round_trip else "") + f" ({scenario.trips} trip(s))"
            if scenario.service else f"{scenario.method} plan for {scenario.trip_time_s:g} s")
    print(f"metro_ato {__version__}: {what}, "
          f"{scenario.controller} with T_d {scenario.delay_s:g} s, tau {scenario.lag_s:g} s, "
          f"domain {domain}{' (reserved)' if shared is None else ''}, namespace "
          f"{scenario.namespace or '/'}, run {scenario.run_id}, "
          f"{'processes' if args.processes else 'one process'}", flush=True)
    if shared is not None:
        warn_collision(shared)
    started = time.perf_counter()
    try:
        if not wait_for_client(view, args):
            return EXIT_INTERRUPTED
        try:
            if args.processes:
                info = run_processes(scenario, mcap, domain, out, view)
            else:
                info = run_in_process(scenario, mcap, domain, args.executor, view)
        except MetroAtoError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_FAILED
        if view is not None:
            view.close()
            info["foxglove"] = view_summary(view)
        info["total_wall_s"] = time.perf_counter() - started
        info["isolation"] = {
            "domain_id": domain, "domain_reserved": shared is None,
            "namespace": scenario.namespace or "/", "run_id": scenario.run_id,
            "discovery": os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", ""),
            "collisions": ([shared] if shared else []) + info.pop("collisions", [])}
        return finish_run(scenario, args, info, mcap, out, versions())
    finally:
        if view is not None:
            view.close()
        signal.signal(signal.SIGTERM, previous)
