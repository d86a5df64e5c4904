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
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from metro_ato.errors import MetroAtoError

EXECUTORS = ("events", "single")


def make_executor(kind: str, context: Context):
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    raise MetroAtoError(f"executor {kind!r} is not allowed: expected one of {', '.join(EXECUTORS)}")


def spin_until(executor, done: Callable[[], bool], timeout_s: float | None,
               context: Context, step_s: float = 0.05, future: Future | None = None) -> bool:
    """Spin until `done()` (True), the timeout or the context's end (False).

    With a `future` that is completed when `done()` turns true, the executor spins in C++
    until then (`spin_until_future_complete`), returning to Python every `step_s` only: the
    per-event Python overhead of a `spin_once` loop was a third of a lockstep step here.
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while context.ok() and not done():
        if deadline is not None and time.monotonic() > deadline:
            return False
        try:
            if future is not None:
                executor.spin_until_future_complete(future, timeout_sec=step_s)
            else:
                executor.spin_once(timeout_sec=step_s)
        except ExternalShutdownException:
            return done()
    return done()


def run_node(node_class, argv: list[str], executor_kind: str = "events") -> int:
    """Entry point of one node in its own process: init, spin until SIGINT/SIGTERM, clean up."""
    context = Context()
    rclpy.init(args=argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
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
        while context.ok() and not stop["now"] and not getattr(node, "exit_requested", False):
            executor.spin_once(timeout_sec=0.1)
        return 0
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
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
