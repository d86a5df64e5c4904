"""Where the points run: a local process pool (the default, nothing to start) or Dask
(`dask.distributed`: a LocalCluster it starts, or the scheduler of a cluster).

Both take the same tasks (module-level functions of `metro_ato.sweep.worker` and plain dict
arguments), so a spec gives the same rows, seed for seed, on either. An engine keeps a bounded
number of tasks in flight (a few per worker) and yields each result as it comes back, in
completion order; a task that fails outside the worker's own error handling (a worker process
that died, a result that cannot be sent back) yields an `EngineFailure` instead.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterable, Iterator, NamedTuple

import psutil

from metro_ato.errors import MetroAtoError
from metro_ato.sweep import worker

IN_FLIGHT_PER_WORKER = 2
WARM_UP_HOLD_S = 0.05
WARM_UP_TIMEOUT_S = 120.0
ENGINES = ("local", "dask-local", "dask")

Task = tuple[Any, tuple]          # (key, arguments of the task function)
# The LocalCluster's scheduler sends every submitted task to a worker at once (no root-task
# queuing: the sweep bounds what is in flight itself, and a worker never waits a scheduler
# round trip between two points), and its workers do not sample their own stacks every 10 ms
# (the statistical profiler of the dashboard, which the sweep does not start).
LOCAL_CLUSTER_CONFIG = {"distributed.scheduler.worker-saturation": float("inf"),
                        "distributed.worker.profile.enabled": False}


class EngineFailure(NamedTuple):
    """A point the engine could not run (the worker died or raised outside the point)."""
    message: str


class EngineError(MetroAtoError):
    """An engine that cannot start (a scheduler that cannot be reached, no workers)."""


def _ignore_interrupt() -> None:
    """Pool workers leave Ctrl-C to the sweep, which shuts them down."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _process_cpu_s(pids: Iterable[int]) -> float:
    total = 0.0
    for pid in pids:
        try:
            t = psutil.Process(pid).cpu_times()
            total += t.user + t.system
        except psutil.Error:
            pass
    return total


class LocalEngine:
    """A pool of `workers` processes on this machine (spawned: the same on every OS)."""

    name = "local"

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None
        self._pids: set[int] = set()
        self._retired_cpu_s = 0.0   # of the pools replaced after a worker died

    def start(self) -> None:
        self._pool = ProcessPoolExecutor(self.workers, initializer=_ignore_interrupt,
                                         mp_context=multiprocessing.get_context("spawn"))
        # Every worker up and importing the core before the first point (a pool spawns its
        # processes as tasks arrive; the sweep's timing should not include the imports).
        # Each warm-up task holds its worker a moment, so the next goes to another one.
        deadline = time.monotonic() + WARM_UP_TIMEOUT_S
        try:
            while len(self._pids) < self.workers and time.monotonic() < deadline:
                futures = [self._pool.submit(worker.worker_pid, WARM_UP_HOLD_S)
                           for _ in range(self.workers)]
                self._pids.update(f.result() for f in futures)
        except (BrokenProcessPool, OSError) as exc:
            self.close()
            raise EngineError(f"the local pool's worker processes did not start ({exc}); a "
                              "script that calls the sweep needs `if __name__ == '__main__':`"
                              ) from None

    def share(self, reference_id: str, path: str) -> str:
        """Workers read a reference from its file (they share this machine's disk)."""
        return path

    def worker_cpu_s(self) -> float:
        """CPU time the worker processes have used so far."""
        return self._retired_cpu_s + _process_cpu_s(self._pids)

    def run(self, fn: Callable, tasks: Iterable[Task]) -> Iterator[tuple[Any, Any]]:
        """Yield (key, result or EngineFailure) for every task. A worker that dies takes the
        pool's tasks in flight with it: those are re-run one at a time in a new pool, so the
        point that kills its worker gets the failure and the others their results."""
        pending = iter(tasks)
        while True:
            lost = yield from self._run_window(fn, pending, IN_FLIGHT_PER_WORKER * self.workers)
            if not lost:
                return
            self._restart()
            for task in lost:
                if (yield from self._run_window(fn, iter([task]), 1)):
                    yield task[0], EngineFailure("the worker process died running this point")
                    self._restart()

    def _run_window(self, fn: Callable, source: Iterator[Task], window: int):
        """Run the tasks of `source`, `window` at a time; return those lost to a broken pool
        (topping up stops at the first one)."""
        assert self._pool is not None
        inflight = {self._pool.submit(fn, *args): (key, args) for key, args in
                    _take(source, window)}
        lost: list[Task] = []
        while inflight:
            done, _ = wait(inflight, return_when=FIRST_COMPLETED)
            for future in done:
                key, args = inflight.pop(future)
                try:
                    value = future.result()
                except BrokenProcessPool:
                    lost.append((key, args))
                    continue
                except Exception as exc:  # noqa: BLE001 (sending the task or its result)
                    value = EngineFailure(worker.error_text(exc))
                yield key, value
            if not lost:
                for key, args in _take(source, window - len(inflight)):
                    inflight[self._pool.submit(fn, *args)] = (key, args)
        return lost

    def _restart(self) -> None:
        self._retired_cpu_s += _process_cpu_s(self._pids)  # (a dead process has no figure)
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
        self._pids.clear()
        self.start()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _take(source: Iterator[Task], n: int) -> Iterator[Task]:
    for _ in range(max(n, 0)):
        try:
            yield next(source)
        except StopIteration:
            return


def _worker_cpu_s() -> float:
    t = psutil.Process().cpu_times()
    return t.user + t.system


class DaskEngine:
    """Dask: a LocalCluster of `workers` single-threaded workers (`address` None) or the
    scheduler at `address` (tcp://HOST:8786). Workers need metro_ato installed; a line or
    train given as a file must be at the same path on every worker."""

    def __init__(self, address: str | None = None, workers: int = 2, processes: bool = True,
                 connect_timeout_s: float = 10.0) -> None:
        self.address, self.workers, self.processes = address, workers, processes
        self.connect_timeout_s = connect_timeout_s
        self.name = "dask" if address else "dask-local"
        self.client = None
        self._cluster = None
        self._shared: dict[str, Any] = {}

    def start(self) -> None:
        import dask  # noqa: PLC0415 (only when used)
        from distributed import Client, LocalCluster  # noqa: PLC0415
        if self.address is None:
            with dask.config.set(LOCAL_CLUSTER_CONFIG):
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                             processes=self.processes, dashboard_address=None,
                                             silence_logs=logging.ERROR)
            self.client = Client(self._cluster)
        else:
            try:
                self.client = Client(self.address, timeout=f"{self.connect_timeout_s}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise EngineError(f"--scheduler {self.address}: cannot reach the Dask "
                                  f"scheduler within {self.connect_timeout_s:g} s "
                                  f"({type(exc).__name__}: {str(exc)[:160]})") from None
        try:
            self.client.wait_for_workers(1, timeout=self.connect_timeout_s)
        except (TimeoutError, OSError):
            self.close()
            raise EngineError(f"--scheduler {self.address}: the scheduler has no workers "
                              f"after {self.connect_timeout_s:g} s") from None
        self.workers = len(self.client.scheduler_info(n_workers=-1)["workers"])
        try:
            self.client.run(worker.worker_pid)
        except Exception as exc:  # noqa: BLE001 (whatever the workers raise)
            self.close()
            raise EngineError(f"Dask workers cannot run metro_ato ({worker.error_text(exc)})"
                              ": install metro_ato where the workers run") from None

    def share(self, reference_id: str, path: str) -> Any:
        """Send the reference to every worker once; tasks take it as an argument."""
        assert self.client is not None
        if reference_id not in self._shared:  # (in a list: a dict would scatter its values)
            self._shared[reference_id] = self.client.scatter(
                [worker.load_reference(path)], broadcast=True, hash=False)[0]
        return self._shared[reference_id]

    def worker_cpu_s(self) -> float:
        assert self.client is not None
        try:
            return float(sum(self.client.run(_worker_cpu_s).values()))
        except Exception:  # noqa: BLE001 (a worker gone: the figure is only informative)
            return float("nan")

    def run(self, fn: Callable, tasks: Iterable[Task]) -> Iterator[tuple[Any, Any]]:
        from distributed import as_completed  # noqa: PLC0415
        assert self.client is not None
        pending = iter(tasks)
        keys: dict[Any, Any] = {}
        completed = as_completed()

        def submit(n: int) -> None:
            for key, args in _take(pending, n):
                future = self.client.submit(fn, *args, key=f"{fn.__name__}-{uuid.uuid4().hex}",
                                            pure=False)
                keys[future.key] = key
                completed.add(future)

        submit(IN_FLIGHT_PER_WORKER * max(self.workers, 1) + 2)
        for future in completed:
            key = keys.pop(future.key)
            try:
                value = future.result()
            except Exception as exc:  # noqa: BLE001 (the task's, or the cluster's)
                if self.client.status != "running":
                    raise EngineError(f"lost the Dask scheduler ({worker.error_text(exc)}): "
                                      "the finished rows are kept; run the sweep again to "
                                      "finish") from None
                value = EngineFailure(worker.error_text(exc))  # e.g. KilledWorker
            yield key, value
            future.release()
            submit(1)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
        self._shared.clear()


def make_engine(engine: str, workers: int | None, scheduler: str | None,
                connect_timeout_s: float = 10.0):
    """The engine named on the command line (`scheduler` implies dask)."""
    n = workers or (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                    else os.cpu_count() or 1)
    if scheduler:
        return DaskEngine(scheduler, connect_timeout_s=connect_timeout_s)
    if engine == "dask-local":
        return DaskEngine(None, workers=n)
    return LocalEngine(n)
