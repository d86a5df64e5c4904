"""The node graph in one process: build, wait until matched, depart, run, close.

`Scenario` holds every option of a run; `node_parameters` turns it into each node's ROS
parameters (the same for one process and for `--processes`). `GraphRun` owns the nodes and the
executor of one process; `Launcher` is the small node that sends `train/depart` and watches
`plan/status` and `train/status`.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

from rclpy.clock import ClockType
from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Empty

from metro_ato.errors import MetroAtoError
from metro_ato.nodes.contract import load_contract
from metro_ato.nodes.messages import MessageError, clock_ns_from_cdr, json_from_msg
from metro_ato.nodes.qos import publisher, subscription
from metro_ato.nodes.runtime import SliceWaker, make_executor, spin_until

NODE_MODULES = {
    "recorder": ("metro_ato.nodes.recorder", "Recorder"),
    "line_data_server": ("metro_ato.nodes.line_server", "LineDataServer"),
    "profile_planner": ("metro_ato.nodes.planner_node", "ProfilePlanner"),
    "tracking_controller": ("metro_ato.nodes.controller_node", "TrackingControllerNode"),
    "train_plant": ("metro_ato.nodes.plant_node", "TrainPlantNode"),
}


@dataclass(frozen=True)
class Scenario:
    line_file: str = ""
    train_file: str = ""
    from_stop: int = 0
    to_stop: int = -1
    regenerative_braking: bool = True
    trip_time_s: float = 147.0
    method: str = "rr-abc"
    budget: int = 0
    speed_limit: str = "safety"
    traction_share: float = 1.0      # tracking headroom of the plan (see PlanningProblem)
    braking_share: float = 0.9
    speed_margin_mps: float = 0.2
    controller: str = "atsmc-dob"
    delay_s: float = 0.8
    lag_s: float = 0.2
    dt_s: float = 0.01
    mass_error_pct: float = 0.0
    resistance_error_pct: float = 0.0
    speed_noise_std_mps: float = 0.0
    seed: int = 1
    rate: float = 0.0
    namespace: str = ""
    # Watchdogs (plant_node, controller_node) and injected link faults (faults.py).
    command_timeout_s: float = 1.0
    watchdog_hold_s: float = 0.3
    max_overrun_s: float = 60.0      # the plant ends a trip this long after the reference
    state_timeout_s: float = 0.3
    state_drop_rate: float = 0.0
    state_spike_rate: float = 0.0
    state_spike_s: float = 0.0
    command_drop_rate: float = 0.0
    command_spike_rate: float = 0.0
    command_spike_s: float = 0.0
    fault_seed: int = 7

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def node_parameters(scenario: Scenario, output_mcap: str | None) -> dict[str, dict[str, Any]]:
    """Each node's ROS parameters for `scenario` (the plant is the clock: no sim time)."""
    sim = {"use_sim_time": True}
    recorder = ",recorder" if output_mcap is not None else ""  # a reader of every stream
    params = {
        "line_data_server": {**sim, "line_file": scenario.line_file,
                             "train_file": scenario.train_file,
                             "from_stop": scenario.from_stop, "to_stop": scenario.to_stop,
                             "regenerative_braking": scenario.regenerative_braking},
        "profile_planner": {**sim, "method": scenario.method,
                            "trip_time_s": float(scenario.trip_time_s), "seed": scenario.seed,
                            "budget": scenario.budget, "speed_limit": scenario.speed_limit,
                            "traction_share": scenario.traction_share,
                            "braking_share": scenario.braking_share,
                            "speed_margin_mps": scenario.speed_margin_mps},
        "tracking_controller": {**sim, "controller": scenario.controller,
                                "dt_s": scenario.dt_s, "delay_s": scenario.delay_s,
                                "lag_s": scenario.lag_s,
                                "state_timeout_s": float(scenario.state_timeout_s),
                                "fault_state_drop_rate": float(scenario.state_drop_rate),
                                "fault_state_spike_rate": float(scenario.state_spike_rate),
                                "fault_state_spike_s": float(scenario.state_spike_s),
                                "fault_state_seed": scenario.fault_seed,
                                "command_readers": "train_plant" + recorder},
        "train_plant": {"dt_s": scenario.dt_s, "delay_s": scenario.delay_s,
                        "lag_s": scenario.lag_s, "mass_error_pct": scenario.mass_error_pct,
                        "resistance_error_pct": scenario.resistance_error_pct,
                        "speed_noise_std_mps": scenario.speed_noise_std_mps,
                        "seed": scenario.seed, "rate": float(scenario.rate),
                        "command_timeout_s": float(scenario.command_timeout_s),
                        "watchdog_hold_s": float(scenario.watchdog_hold_s),
                        "max_overrun_s": float(scenario.max_overrun_s),
                        "fault_command_drop_rate": float(scenario.command_drop_rate),
                        "fault_command_spike_rate": float(scenario.command_spike_rate),
                        "fault_command_spike_s": float(scenario.command_spike_s),
                        "fault_command_seed": scenario.fault_seed + 1,
                        "departure_readers": "tracking_controller" + recorder},
    }
    if output_mcap is not None:
        params["recorder"] = {**sim, "output": output_mcap}
    return params


class Launcher(Node):
    """Sends the departure and keeps the last plan and train status."""

    def __init__(self, **kwargs) -> None:
        super().__init__("launcher", **kwargs)
        self.plan_status: dict[str, Any] = {}
        self.train_status: dict[str, Any] = {}
        self.finished = Future()  # done when the trip ends or planning fails
        self.reads_clock = True   # False when an in-process recorder drives the shared clocks
        self.waker = SliceWaker(self)
        self._depart_pub = publisher(self, "train/depart")
        self._subs = [subscription(self, "plan/status", self._on_plan),
                      subscription(self, "train/status", self._on_train)]

    def _on_plan(self, msg) -> None:
        try:
            self.plan_status = json_from_msg("plan/status", msg)
        except MessageError as exc:
            self.get_logger().error(str(exc))
            return
        if self.plan_status.get("state") == "failed" and not self.finished.done():
            self.finished.set_result("plan-failed")
            self.waker.wake()

    def _on_train(self, msg) -> None:
        try:
            self.train_status = json_from_msg("train/status", msg)
        except MessageError as exc:
            self.get_logger().error(str(exc))
            return
        state = self.train_status.get("state")
        if state in ("arrived", "overrun") and not self.finished.done():
            self.finished.set_result(state)
            self.waker.wake()

    def depart(self) -> None:
        self._depart_pub.publish(Empty())

    def unmatched(self, expected_nodes: set[str]) -> list[str]:
        """Contract links not yet matched, as 'topic: what is missing' (empty: all matched)."""
        missing = []
        for spec in load_contract().values():
            name = self.resolve_topic_name(spec.name)
            wanted_pub = spec.publisher in expected_nodes
            subs = [s for s in spec.subscribers if s in expected_nodes
                    or s == "launcher" and (self.reads_clock or spec.name != "/clock")]
            if wanted_pub and self.count_publishers(name) < 1:
                missing.append(f"{name}: no publisher")
            if self.count_subscribers(name) < len(subs):
                missing.append(f"{name}: {self.count_subscribers(name)} of {len(subs)} "
                               "subscribers")
        return missing


def build_node(name: str, context: Context, parameters: dict[str, Any], namespace: str):
    module_name, class_name = NODE_MODULES[name]
    from importlib import import_module
    cls = getattr(import_module(module_name), class_name)
    overrides = [Parameter(k, value=v) for k, v in parameters.items()]
    return cls(context=context, namespace=namespace or "/", parameter_overrides=overrides)


def share_sim_time(owner: Node, nodes: list[Node], recorder=None):
    """Drive the ROS clocks of `owner` and `nodes` from one raw /clock subscription on `owner`,
    or, given the in-process `recorder`, from the recorder's own /clock subscription.

    Every node on sim time subscribes to /clock by itself; in one process that multiplied the
    cost of a lockstep step (each extra /clock reader cost ~90 us per step here, more than the
    plant and the controller together). The nodes keep `use_sim_time = true` and their clocks
    keep following /clock; only the subscription is shared. It is raw and parsed with struct:
    rclpy's own (typed Clock, then one `set_ros_time_override` per clock) cost ~45 us per step,
    this ~10 us. rclpy has no public handle on a node's time source, hence `_time_source`
    (pinned rclpy; tests/launch cover it). Driven by the recorder, the graph has one /clock
    reader instead of two (~10 % of a lockstep step here); the owner then does not subscribe to
    /clock at all. Returns the owner's subscription, or None.
    """
    source = owner._time_source
    for node in nodes:
        node._time_source.detach_node()   # drops the node's own /clock subscription
        source.attach_clock(node.get_clock())
    clocks = [node.get_clock() for node in (owner, *nodes)]
    source.detach_node()                  # the owner's typed subscription: replaced below
    handles = [clock.handle for clock in clocks]
    ros_time = ClockType.ROS_TIME
    rcl_time_point = rclpy_implementation.rcl_time_point_t

    def set_time(time_ns: int) -> None:
        # The C handles directly (what rclpy.time.Time and ROSClock.set_ros_time_override wrap,
        # minus their checks and locks, 3x cheaper): only the executor thread uses these clocks.
        time_point = rcl_time_point(time_ns, ros_time)
        for handle in handles:
            handle.set_ros_time_override(time_point)

    if recorder is not None:
        recorder.clock_listeners.append(set_time)
        return None

    def on_clock(data: bytes) -> None:
        set_time(clock_ns_from_cdr(data))

    return owner.create_subscription(ClockMsg, "/clock", on_clock,
                                     QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                                     raw=True)


class GraphRun:
    """Every node of a scenario in one process, on one executor."""

    def __init__(self, scenario: Scenario, context: Context, output_mcap: str | None,
                 executor_kind: str = "events", nodes: tuple[str, ...] | None = None,
                 clock_from_recorder: bool = False) -> None:
        """`clock_from_recorder`: the recorder's /clock subscription drives every node's clock
        and the launcher reads no /clock (one reader less; see `share_sim_time`)."""
        self.scenario, self.context = scenario, context
        self.trips_started = 0
        self.executor = make_executor(executor_kind, context)
        self.nodes: dict[str, Node] = {}
        params = node_parameters(scenario, output_mcap)
        wanted = nodes or tuple(NODE_MODULES)
        try:
            for name in NODE_MODULES:  # the recorder first: it must not miss anything
                if name in wanted and name in params:
                    self.nodes[name] = build_node(name, context, params[name],
                                                  scenario.namespace)
            self.launcher = Launcher(context=context, namespace=scenario.namespace or "/",
                                     parameter_overrides=[Parameter("use_sim_time", value=True)])
            recorder = self.nodes.get("recorder") if clock_from_recorder else None
            if recorder is not None and not recorder.get_parameter("use_sim_time").value:
                recorder = None  # its /clock callback parses the clock only on sim time
            self.launcher.reads_clock = recorder is None
            self._clock_sub = share_sim_time(self.launcher, [
                n for n in self.nodes.values() if n.get_parameter("use_sim_time").value],
                recorder)
        except BaseException:
            self.close()
            raise
        for node in [*self.nodes.values(), self.launcher]:
            self.executor.add_node(node)

    def spin_until(self, done, timeout_s: float | None, fast: bool = False) -> bool:
        waker = self.launcher.waker if fast else None
        return spin_until(self.executor, done, timeout_s, self.context, 0.05, waker)

    def wait_until_matched(self, timeout_s: float = 20.0) -> list[str]:
        expected = set(self.nodes)
        self.spin_until(lambda: not self.launcher.unmatched(expected), timeout_s)
        return self.launcher.unmatched(expected)

    def run_trip(self, plan_timeout_s: float = 300.0, trip_timeout_s: float = 3600.0,
                 progress=None, stop=None) -> str:
        """Depart, then spin until the train arrives, the plan fails or a timeout. Called again,
        it runs the next trip of a service (the plant counts them in `train/status`)."""
        missing = self.wait_until_matched()
        if missing:
            raise MetroAtoError("the graph did not connect: " + "; ".join(missing))
        self.trips_started += 1
        trip = self.trips_started

        def train_state() -> str | None:  # the state of this trip (None: not yet reported)
            status = self.launcher.train_status
            return status.get("state") if status.get("trip", 1) == trip else None
        self.launcher.depart()
        deadline = time.monotonic() + plan_timeout_s
        last_report = 0.0

        def done() -> bool:
            nonlocal last_report
            plan_state = self.launcher.plan_status.get("state")
            state = train_state()
            if progress is not None and time.monotonic() - last_report > 1.0:
                last_report = time.monotonic()
                progress(self.launcher.plan_status, self.launcher.train_status)
            if plan_state == "failed" or state in ("arrived", "overrun") or stop:
                return True
            return state != "running" and time.monotonic() > deadline

        # While the planner works in its thread, spin in Python (EventsExecutor's C++ spin holds
        # the GIL and would starve it); once the train runs, spin in C++ slices.
        planner = self.nodes.get("profile_planner")
        self.spin_until(lambda: done() or train_state() == "running"
                        and not (planner is not None and planner.busy()), plan_timeout_s)
        # Real-time mode is paced by the plant's own steady timer: under it, EventsExecutor's C++
        # spin never returned to Python (the slice timer starved), so it spins in Python.
        self.spin_until(done, trip_timeout_s, fast=self.scenario.rate == 0)
        self.drain()
        if stop:
            return "interrupted"
        if self.launcher.plan_status.get("state") == "failed":
            return "plan-failed"
        return train_state() or "timeout"

    def drain(self, quiet_s: float = 0.3, timeout_s: float = 5.0) -> None:
        """Spin until the recorder has received nothing new for `quiet_s` (what the nodes sent
        last, e.g. the final state after the arrival status, is still on its way)."""
        recorder = self.nodes.get("recorder")
        if recorder is None:
            return
        deadline = time.monotonic() + timeout_s
        last, quiet_since = -1, time.monotonic()
        while time.monotonic() < deadline and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)
            total = sum(recorder.received.values())
            if total != last:
                last, quiet_since = total, time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                return

    def close(self) -> None:
        """Finish the recording first, then destroy every node."""
        recorder = self.nodes.get("recorder")
        if recorder is not None:
            recorder.close()
        if hasattr(self, "executor"):
            self.executor.shutdown()
        for node in list(self.nodes.values()) + [getattr(self, "launcher", None)]:
            if node is not None:
                node.destroy_node()
        self.nodes.clear()
