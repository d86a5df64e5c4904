"""Where the suite's time goes: wall and CPU time per test, fixtures included.

    METRO_ATO_TEST_TIMES=/tmp/times .venv/bin/python -m pytest -p tests.timing ... tests
    .venv/bin/python -m tests.timing /tmp/times     # the costliest files and tests

Each process (each xdist worker) appends one JSON line per test to PREFIX.<worker>.jsonl:
[node id, wall s, CPU s of this process, CPU s of its children that ended during the test].
CPU time is what to compare on a shared machine; the wall time depends on its load.
"""
from __future__ import annotations

import glob
import json
import os
import resource
import sys
import time
from collections import defaultdict

import pytest


def _cpu_s() -> tuple[float, float]:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    wall0, (own0, children0) = time.perf_counter(), _cpu_s()
    try:
        return (yield)
    finally:
        prefix = os.environ.get("METRO_ATO_TEST_TIMES")
        if prefix:
            own1, children1 = _cpu_s()
            row = [item.nodeid, time.perf_counter() - wall0, own1 - own0,
                   children1 - children0]
            worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
            with open(f"{prefix}.{worker}.jsonl", "a", encoding="utf-8") as f:
                f.write(json.dumps(row) + "\n")


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m tests.timing PREFIX", file=sys.stderr)
        return 2
    rows = []
    for path in sorted(glob.glob(glob.escape(argv[0]) + ".*.jsonl")):
        with open(path, encoding="utf-8") as f:
            rows += [json.loads(line) for line in f]
    if not rows:
        print(f"error: no {argv[0]}.*.jsonl", file=sys.stderr)
        return 2
    by_file: dict[str, list[float]] = defaultdict(lambda: [0, 0.0, 0.0])
    for nodeid, wall_s, own_s, children_s in rows:
        entry = by_file[nodeid.split("::")[0]]
        entry[0] += 1
        entry[1] += wall_s
        entry[2] += own_s + children_s
    total_cpu_s = sum(e[2] for e in by_file.values())
    print(f"{len(rows)} tests, {total_cpu_s:.1f} s CPU (children included)")
    print("  CPU s   wall s  tests  file")
    for name, (count, wall_s, cpu_s) in sorted(by_file.items(), key=lambda kv: -kv[1][2])[:25]:
        print(f"{cpu_s:7.1f} {wall_s:8.1f} {count:6d}  {name}")
    print("  CPU s   wall s  test")
    for nodeid, wall_s, own_s, children_s in sorted(rows, key=lambda r: -(r[2] + r[3]))[:25]:
        print(f"{own_s + children_s:7.1f} {wall_s:8.1f}  {nodeid}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
