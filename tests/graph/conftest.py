"""DDS isolation for graph tests: a fresh context per test, an own domain id, localhost only.

A domain id is reserved by binding a local TCP port derived from it, so parallel test
processes (or CI jobs on one machine) never share a domain.
"""
from __future__ import annotations

import os
import socket

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_SEVERITY_THRESHOLD", "WARN")

_PORT_BASE = 47100
_held: list[socket.socket] = []


def reserve_domain_id(first: int = 40, last: int = 100) -> int:
    for domain in range(first, last + 1):
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            sock.bind(("127.0.0.1", _PORT_BASE + domain))
        except OSError:
            sock.close()
            continue
        _held.append(sock)
        return domain
    raise RuntimeError("no free ROS domain id in [40, 100]")


def release_domain_id(domain: int) -> None:
    for sock in list(_held):
        if sock.getsockname()[1] == _PORT_BASE + domain:
            sock.close()
            _held.remove(sock)


@pytest.fixture
def ros_context():
    """(context, domain_id): rclpy initialised on a fresh context and domain; shut down after."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    domain = reserve_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield context, domain
    finally:
        if context.ok():
            rclpy.shutdown(context=context)
        release_domain_id(domain)
