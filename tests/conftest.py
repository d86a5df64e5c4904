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


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "ros_context" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.dds)


@pytest.fixture(autouse=True)
def _core_tests_start_no_participant(request, monkeypatch):
    if CORE_ONLY and request.node.get_closest_marker("dds") is None:
        import rclpy

        def refuse(*_args, **_kwargs):
            raise AssertionError(f"{request.node.nodeid} starts a DDS participant: mark it "
                                 "pytest.mark.dds")
        monkeypatch.setattr(rclpy, "init", refuse)
    yield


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
