"""The node graph in one process: build, wait until matched, depart, run, close.

`GraphRun` owns the nodes of a `Scenario` (launch/scenario.py), the `Launcher` that sends
`train/depart` and watches the statuses (launcher.py), and the executor of one process.
"""
from __future__ import annotations

import time
from typing import Any, Callable

from rclpy.clock import ClockType
from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from metro_ato.errors import MetroAtoError
from metro_ato.launch.scenario import Scenario, node_parameters
from metro_ato.nodes.launcher import Launcher
from metro_ato.nodes.messages import clock_ns_from_cdr
from metro_ato.nodes.parameters import NODES
from metro_ato.nodes.runtime import drain, make_executor, spin_until

NODE_MODULES = {name: (spec.module, spec.class_name) for name, spec in NODES.items()}


def build_node(name: str, context: Context, parameters: dict[str, Any], namespace: str):
    """Node `name` of the graph on `context`, with `parameters`, in `namespace`."""
    module_name, class_name = NODE_MODULES[name]
    from importlib import import_module
    cls = getattr(import_module(module_name), class_name)
    overrides = [Parameter(k, value=v) for k, v in parameters.items()]
    return cls(context=context, namespace=namespace or "/", parameter_overrides=overrides)


def share_sim_time(owner: Node, nodes: list[Node], recorder=None):
    """Drive the ROS clocks of `owner` and `nodes` from one raw /clock subscription on `owner`,
    or, given the in-process `recorder`, from the recorder's own /clock subscription.

    Every node on sim time subscribes to /clock by itself, and in one process each extra /clock
    reader adds more to a lockstep step than the plant and the controller together
    (docs/RECORDING.md has the figures). The nodes keep `use_sim_time = true` and their clocks
    keep following /clock; only the subscription is shared. It is raw and parsed with struct,
    cheaper than rclpy's typed Clock and one `set_ros_time_override` per clock. rclpy has no
    public handle on a node's time source, hence `_time_source` (pinned rclpy; tests/launch
    cover it). Driven by the recorder, the graph has one /clock reader instead of two; the owner
    then does not subscribe to /clock at all. Returns the owner's subscription, or None.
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
                 clock_from_recorder: bool = False,
                 on_collision: Callable[[str], None] | None = None) -> None:
        """`clock_from_recorder`: the recorder's /clock subscription drives every node's clock
        and the launcher reads no /clock (one reader less; see `share_sim_time`)."""
        self.scenario, self.context = scenario, context
        self.trips_started = 0
        self.executor = make_executor(executor_kind, context)
        self.nodes: dict[str, Node] = {}
        params = node_parameters(scenario, output_mcap)
        wanted = nodes or tuple(NODE_MODULES)
        launcher = None
        try:
            for name in NODE_MODULES:  # the recorder first: it must not miss anything
                if name in wanted and name in params:
                    self.nodes[name] = build_node(name, context, params[name],
                                                  scenario.namespace)
            launcher = Launcher(scenario.run_id, on_collision, context=context,
                                namespace=scenario.namespace or "/",
                                parameter_overrides=[Parameter("use_sim_time", value=True)])
            recorder = self.nodes.get("recorder") if clock_from_recorder else None
            if recorder is not None and not recorder.get_parameter("use_sim_time").value:
                recorder = None  # its /clock callback parses the clock only on sim time
            launcher.reads_clock = recorder is None
            self._clock_sub = share_sim_time(launcher, [
                n for n in self.nodes.values() if n.get_parameter("use_sim_time").value],
                recorder)
        except BaseException:
            self._close(launcher)
            raise
        self.launcher = launcher
        for node in [*self.nodes.values(), launcher]:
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
        for message in self.launcher.foreign_publishers(set(self.nodes)):
            self.launcher.collision(message)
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
        worker = None if planner is None else planner.worker
        self.spin_until(lambda: done() or train_state() == "running"
                        and not (worker is not None and worker.busy()), plan_timeout_s)
        # Real-time mode is paced by the plant's own steady timer: under it, EventsExecutor's C++
        # spin never returned to Python (the slice timer starved), so it spins in Python. A
        # line service's planner re-plans in its thread during the trip: while it works, the
        # graph spins in Python too (the planner wakes the slice when it gets work).
        if worker is not None and self.launcher.waker.wake not in worker.on_work:
            worker.on_work.append(self.launcher.waker.wake)
        busy = (lambda: False) if worker is None else worker.busy
        deadline = time.monotonic() + trip_timeout_s
        while not done() and time.monotonic() < deadline:
            left = deadline - time.monotonic()
            self.spin_until(lambda: done() or busy(), left, fast=self.scenario.rate == 0)
            if busy():
                self.spin_until(lambda: done() or not busy(), deadline - time.monotonic())
        self.drain()
        if stop:
            return "interrupted"
        if self.launcher.plan_status.get("state") == "failed":
            return "plan-failed"
        return train_state() or "timeout"

    def drain(self) -> None:
        """Let the recorder take in what is still on its way (`runtime.drain`)."""
        recorder = self.nodes.get("recorder")
        if recorder is not None:
            drain(self.executor, recorder, self.context)

    def close(self) -> None:
        """Finish the recording first, then destroy every node."""
        self._close(self.launcher)

    def _close(self, launcher: Launcher | None) -> None:
        """`close` with the launcher, or, when building the graph failed, the one it built."""
        recorder = self.nodes.get("recorder")
        if recorder is not None:
            recorder.close()
        self.executor.shutdown()
        for node in [*self.nodes.values(), launcher]:
            if node is not None:
                node.destroy_node()
        self.nodes.clear()
