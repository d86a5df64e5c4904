"""The planner's worker thread (nodes/worker.py), without a node: a request while it works
runs the job once more when it is done, the requests of one run fold into one, none is lost."""
from __future__ import annotations

import threading

from metro_ato.nodes.worker import Worker


def test_requests_while_it_works_run_the_job_once_more():
    release, started = threading.Event(), threading.Event()
    runs, wakes = [], []

    def job():
        runs.append(threading.current_thread().name)
        started.set()
        if len(runs) == 1:
            assert release.wait(10.0)

    worker = Worker(job, "test-worker")
    worker.on_work.append(lambda: wakes.append(len(runs)))
    assert not worker.busy()
    worker.request()
    assert started.wait(10.0) and worker.busy()
    for _ in range(3):   # while the first run works: fold into one more run
        worker.request()
    release.set()
    worker.join(timeout_s=10.0)
    assert not worker.busy() and runs == ["test-worker", "test-worker"]
    assert len(wakes) == 1   # only a request that starts the thread wakes
    worker.request()         # idle again: a new thread, a new wake
    worker.join(timeout_s=10.0)
    assert len(runs) == 3 and len(wakes) == 2 and not worker.busy()


def test_join_of_an_idle_worker_returns_at_once():
    worker = Worker(lambda: None, "idle")
    worker.join(timeout_s=0.0)
    assert not worker.busy()
