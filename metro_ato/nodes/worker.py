"""A worker thread that runs one job again for every request, never two at once.

The planner node plans in it, so that the node keeps answering while a plan is made.
`request()` starts the thread, or, while the thread works, has it run the job once more when
it is done: the requests that come while it works fold into one run, and none is lost. The
job handles its own errors (the planner publishes them on `plan/status`). Each callable in
`on_work` is called when a request starts the thread (the launcher's waker: the graph spins in
Python while the planner works). Imports no rclpy.
"""
from __future__ import annotations

import threading
from typing import Callable


class Worker:
    """Runs `job()` in a daemon thread named `name`; see the module docstring."""

    def __init__(self, job: Callable[[], None], name: str) -> None:
        self._job, self._name = job, name
        self.on_work: list[Callable[[], None]] = []
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._pending = False

    def request(self) -> None:
        """Run the job: now in a new thread, or once more after the run in progress."""
        with self._lock:
            if self._thread is not None:   # it runs the job again when done (`_run`)
                self._pending = True
                return
            self._thread = threading.Thread(target=self._run, daemon=True, name=self._name)
            self._thread.start()
        for wake in self.on_work:
            wake()

    def busy(self) -> bool:
        """The thread runs (a job, or the one more a request asked for)."""
        return self._thread is not None

    def join(self, timeout_s: float) -> None:
        """Wait up to `timeout_s` for the thread to finish, if it runs."""
        thread = self._thread
        if thread is not None:
            thread.join(timeout=timeout_s)

    def _run(self) -> None:
        while True:
            self._job()
            with self._lock:
                if not self._pending:
                    self._thread = None
                    return
                self._pending = False
