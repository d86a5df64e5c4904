"""ROS domain ids reserved per process, so that concurrent runs on one machine never share one.

A domain id is held by binding a local TCP port derived from it (`PORT_BASE + id`): the
operating system releases the port when the holder exits, however it exits, so a crashed run
never leaves a stale reservation. Runs and test processes reserve from the same ports.
"""
from __future__ import annotations

import socket

PORT_BASE = 47100
MAX_DOMAIN_ID = 101          # the ids ROS 2 guarantees on Linux
RUN_DOMAINS = (1, 39)        # picked by default by run_ato.py / replay.py
TEST_DOMAINS = (40, 100)     # picked by the test suite

_held: dict[int, socket.socket] = {}


def reserve_domain_id(first: int = RUN_DOMAINS[0], last: int = RUN_DOMAINS[1]) -> int:
    """The lowest free domain id in [first, last] (one this process does not hold yet either),
    held until `release_domain_id` or exit."""
    for domain in range(first, last + 1):
        if domain not in _held and try_reserve_domain_id(domain):
            return domain
    raise RuntimeError(f"no free ROS domain id in [{first}, {last}]: every one is held by "
                       "another run on this machine")


def try_reserve_domain_id(domain: int) -> bool:
    """Hold `domain` for this process; False when another process holds it."""
    if domain in _held:
        return True
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind(("127.0.0.1", PORT_BASE + domain))
    except OSError:
        sock.close()
        return False
    _held[domain] = sock
    return True


def release_domain_id(domain: int) -> None:
    """Give `domain` back (a no-op when this process does not hold it)."""
    sock = _held.pop(domain, None)
    if sock is not None:
        sock.close()
