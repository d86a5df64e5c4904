"""Shared fixtures: the default (Qingdao) scenario, the bundled TTOBench data folder, the DDS
isolation of every test that starts a participant (`ros_context`, `reserve_test_domain`), and
`mutate` for the bad-file tests."""
from __future__ import annotations

import copy
import os
from pathlib import Path

import pytest

from metro_ato.io import load_interval, load_train
from metro_ato.io.catalog import TTOBENCH_DIR
from metro_ato.launch.isolation import TEST_DOMAINS, release_domain_id, reserve_domain_id
from metro_ato.safety import compute_safety_limits

REPO = Path(__file__).resolve().parents[1]
TTOBENCH = TTOBENCH_DIR

# DDS isolation: localhost discovery, and an own domain id per test (reserved per process).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_SEVERITY_THRESHOLD", "WARN")
# `make test-core` runs what starts no DDS participant (-m "not dds"); there, a test that starts
# one in this process without the marker fails instead of passing as a core test.
CORE_ONLY = os.environ.get("METRO_ATO_TEST_CORE") == "1"


# Tests that measure wall-clock behaviour (signals at a message count, real-time pacing, node
# processes started and killed, clients of the live view): `make test` runs them after the
# parallel part, alone, so that the other worker's CPU load does not decide them. Lockstep
# runs (concurrent ones included) give the same result under any load and run in parallel.
SERIAL_FILES = {
    "tests/nodes/test_recorder_signals.py", "tests/nodes/test_faults.py",
    "tests/launch/test_foxglove.py", "tests/view/test_server.py",
}
SERIAL_TESTS = {
    "tests/launch/test_graph_trip.py::test_real_time_rate_paces_the_plant",
    "tests/launch/test_replay_and_processes.py::test_one_process_per_node_completes_a_trip",
}
SERIAL_UNITS = SERIAL_FILES | {test.split("::")[0] for test in SERIAL_TESTS}


# The parallel part (`--dist loadfile --no-loadscope-reorder`) hands each worker whole files in
# collection order. The longest files come first, so that none of them starts last and keeps
# one worker busy alone at the end; the other files keep their order.
LONG_FILES = (
    "tests/launch/test_isolation.py", "tests/sweep/test_run.py",
    "tests/launch/test_replay_and_processes.py", "tests/launch/test_line_service.py",
    "tests/launch/test_graph_trip.py", "tests/plant/test_atp.py",
    "tests/planning/test_bound.py", "tests/journey/test_net_curves.py",
    "tests/sim/test_running_time.py", "tests/io/test_fuzz.py", "tests/service/test_service.py",
    "tests/planning/test_lines.py",
)
# Files that share a costly session fixture go to one worker with the file named here, so that
# the fixture is built once: small_run (a sweep through a process pool), service_plans, the
# tracking references reference_153 and planned_147 (tests/control/conftest.py), the plans of
# every method plans_150 (tests/planning/conftest.py), the journey plan small_plan
# (tests/journey/conftest.py).
SHARED_FIXTURE_FILE = {
    "tests/sweep/test_kill_resume.py": "tests/sweep/test_run.py",
    "tests/service/test_service.py": "tests/launch/test_line_service.py",
    **{f"tests/control/{name}.py": "tests/plant/test_atp.py" for name in (
        "test_closed_loop", "test_compiled", "test_controllers", "test_reference",
        "test_supervision", "test_recovery", "test_stop_and_departure")},
    **{f"tests/planning/{name}.py": "tests/planning/test_bound.py" for name in (
        "test_contracts", "test_fitness", "test_optimal")},
    **{f"tests/journey/{name}.py": "tests/journey/test_net_curves.py" for name in (
        "test_planner", "test_replan")},
}


def _unit_of(nodeid: str) -> str:
    """The file (or the file it shares a session fixture with) an xdist worker gets whole."""
    file = nodeid.split("::", 1)[0]
    return SHARED_FIXTURE_FILE.get(file, file)


def _selects_only_serial(config) -> bool:
    """Whether -m selects no test without the `serial` marker (with `dds` or without)."""
    from _pytest.mark.expression import Expression

    markexpr = config.getoption("markexpr")
    if not markexpr:
        return False
    expression = Expression.compile(markexpr)
    return not any(expression.evaluate(lambda name, marks=marks, **_: name in marks)
                   for marks in ((), ("dds",)))


def pytest_ignore_collect(collection_path, config):
    """The serial part (-m serial) does not import the files that hold no serial test."""
    if (collection_path.suffix == ".py" and collection_path.name.startswith("test_")
            and _selects_only_serial(config)):
        relative = collection_path.resolve().relative_to(REPO).as_posix()
        return relative not in SERIAL_UNITS or None
    return None


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "ros_context" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.dds)
        if (item.nodeid.split("::")[0] in SERIAL_FILES
                or item.nodeid.split("[")[0] in SERIAL_TESTS):
            item.add_marker(pytest.mark.serial)
    if hasattr(config, "workerinput"):  # an xdist worker: the longest units first
        first_seen: dict[str, int] = {}
        for item in items:
            first_seen.setdefault(_unit_of(item.nodeid), len(first_seen))
        items.sort(key=lambda item: (
            LONG_FILES.index(u) if (u := _unit_of(item.nodeid)) in LONG_FILES
            else len(LONG_FILES), first_seen[u]))


def pytest_xdist_make_scheduler(config, log):
    """--dist loadfile, with the files of SHARED_FIXTURE_FILE on the worker of their partner."""
    if config.getoption("dist") != "loadfile":
        return None
    from xdist.scheduler import LoadFileScheduling

    class SharedFixtureFileScheduling(LoadFileScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return _unit_of(nodeid)
    return SharedFixtureFileScheduling(config, log)


def reserve_test_domain() -> int:
    """A domain id no other process on this machine (test or run) holds."""
    return reserve_domain_id(*TEST_DOMAINS)


@pytest.fixture
def ros_context():
    """(context, domain_id): rclpy initialised on a fresh context and domain; shut down after."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    domain = reserve_test_domain()
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield context, domain
    finally:
        if context.ok():
            rclpy.shutdown(context=context)
        release_domain_id(domain)


@pytest.fixture(scope="session")
def qingdao():
    vehicle, line = load_train(), load_interval()
    return vehicle, line, compute_safety_limits(vehicle, line)


DELETE = object()


def mutate(doc, path, value):
    """Set (or delete, when value is DELETE) doc[path...] in a deep copy."""
    doc = copy.deepcopy(doc)
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


# A small line service planned once per session (tests/service, tests/launch): stops 4..6 of
# the Yizhuang line (two sections, 1020 m and 1511 m) with the Beijing train, 30 s dwell, 8 %
# supplement, up and down.
SERVICE_STOPS = (4, 6)


@pytest.fixture(scope="session")
def service_plans():
    from metro_ato.io import load_line
    from metro_ato.journey.planner import plan_journey
    from metro_ato.journey.settings import CurveSettings
    from metro_ato.journey.timetable import plain_journey
    from metro_ato.planning import PlanningProblem

    settings = CurveSettings(split_passing=False, certify=False, adaptive_rounds=0,
                             refine_rounds=0)
    track = load_line("ttobench:CN_Songjiazhuang_Yizhuang")
    template = PlanningProblem(load_train("ttobench:CN_Beijing_Subway"), track.interval(0, 1),
                               1.0, braking_share=0.9, speed_margin_mps=0.2)
    a, b = SERVICE_STOPS
    up = plain_journey(track, template, a, b, "up", 30.0, supplement=0.08)
    down = plain_journey(track, template, b, a, "down", 30.0, supplement=0.08)
    return {"up": plan_journey(up, template, settings=settings),
            "down": plan_journey(down, template, settings=settings)}

