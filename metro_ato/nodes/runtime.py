"""Executors, spinning and process entry points shared by the nodes and the launcher.

EventsExecutor is about ten times faster here but has pitfalls (ROS2_NOTES.md): callbacks must
take one argument, and `spin()` without a timeout ignores SIGINT, so every loop here spins with
`spin_once(timeout_sec=...)` while the context is ok.
"""
from __future__ import annotations

import signal
import sys
import time
from typing import Callable

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from metro_ato.errors import MetroAtoError

EXECUTORS = ("events", "single")


def make_executor(kind: str, context: Context):
    """An executor of `kind` (events or single) on `context`."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    raise MetroAtoError(f"executor {kind!r} is not allowed: expected one of {', '.join(EXECUTORS)}")


def spin_until(executor, done: Callable[[], bool], timeout_s: float | None,
               context: Context, step_s: float = 0.05, waker: "SliceWaker | None" = None) -> bool:
    """Spin until `done()` (True), the timeout or the context's end (False).

    With a `waker`, the executor spins in C++ (`spin_until_future_complete`) for slices that
    the waker's steady timer ends every `step_s`, instead of returning to Python after every
    event (the per-event overhead of a `spin_once` loop is a large share of a lockstep step:
    docs/RECORDING.md).
    (EventsExecutor's timeout alone is not a way out: it never returns while events keep
    coming, so a busy graph would ignore Ctrl-C until the trip ended.)
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while context.ok() and not done():
        if deadline is not None and time.monotonic() > deadline:
            return False
        try:
            if waker is not None:
                # The timeout is needed even though the waker completes the slice: without
                # one, EventsExecutor never noticed the completed future here.
                executor.spin_until_future_complete(waker.new_slice(), timeout_sec=1.0)
            else:
                executor.spin_once(timeout_sec=step_s)
        except ExternalShutdownException:
            return done()
    return done()


class SliceWaker:
    """A steady-clock timer on `node` that ends the current spin slice every `period_s`;
    `wake()` ends it at once (e.g. when the trip has finished)."""

    def __init__(self, node, period_s: float = 0.2) -> None:
        from rclpy.clock import Clock, ClockType
        self._future: Future | None = None
        self._timer = node.create_timer(period_s, self.wake,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def new_slice(self) -> Future:
        self._future = Future()
        return self._future

    def wake(self) -> None:
        if self._future is not None and not self._future.done():
            self._future.set_result(True)


class StopRequest:
    """SIGINT/SIGTERM set a flag (no exception inside executor callbacks); loops check it."""

    def __init__(self) -> None:
        self.signal_name: str | None = None
        self._previous = {}

    def __enter__(self) -> "StopRequest":
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, _frame) -> None:
        self.signal_name = signal.Signals(signum).name

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def __bool__(self) -> bool:
        return self.signal_name is not None


def drain(executor, recorder, context: Context, quiet_s: float = 0.3,
          timeout_s: float = 5.0) -> None:
    """Spin until `recorder` has received nothing new for `quiet_s` (what the nodes sent last,
    e.g. the final state after the arrival status, is still on its way), `timeout_s` at most."""
    deadline = time.monotonic() + timeout_s
    last, quiet_since = -1, time.monotonic()
    while time.monotonic() < deadline and context.ok():
        executor.spin_once(timeout_sec=0.02)
        total = sum(recorder.received.values())
        if total != last:
            last, quiet_since = total, time.monotonic()
        elif time.monotonic() - quiet_since >= quiet_s:
            return


def run_node(node_class, argv: list[str], executor_kind: str = "events") -> int:
    """Entry point of one node in its own process: init, spin until SIGINT/SIGTERM, clean up."""
    context = Context()
    try:
        rclpy.init(args=argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as exc:  # an unreadable --params-file, a malformed -p rule
        reason = str(exc).split(", at /")[0].removeprefix("failed to initialize rcl: ")
        print(f"error: {node_class.__name__}: {reason} (expected: --params-file FILE holding a "
              "YAML mapping of node names, -p name:=value)", file=sys.stderr)
        return 2
    stop = {"now": False}

    def on_signal(signum, _frame):
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = executor = None
    try:
        node = node_class(context=context, cli_args=argv[1:] if len(argv) > 1 else None)
        executor = make_executor(executor_kind, context)
        executor.add_node(node)
        while context.ok() and not stop["now"]:
            executor.spin_once(timeout_sec=0.1)
        if hasattr(node, "received"):  # a recorder: take in what is still on its way
            drain(executor, node, context)
        return 0
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ParameterException as exc:  # a value outside a declared range, a wrong type
        print(f"error: {node_class.__name__}: {exc}", file=sys.stderr)
        return 2
    finally:
        if hasattr(node, "close"):
            node.close()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
