"""ROS domain ids reserved per process, so that concurrent runs on one machine never share one.

A domain id is held by binding a local TCP port derived from it (`PORT_BASE + id`): the
operating system releases the port when the holder exits, however it exits, so a crashed run
never leaves a stale reservation. Runs and test processes reserve from the same ports.

A free id is not necessarily a quiet one: DDS keeps a participant of a killed process in
discovery until its lease runs out (tens of seconds), so the next run on that id would see its
publishers. Free ids are therefore taken least recently used first; the time of last use is the
modification time of a marker file per id in the temporary directory.
"""
from __future__ import annotations

import os
import socket
import tempfile
import time
from pathlib import Path

PORT_BASE = 47100
MAX_DOMAIN_ID = 101          # the ids ROS 2 guarantees on Linux
RUN_DOMAINS = (1, 39)        # picked by default by run_ato.py / replay.py
TEST_DOMAINS = (40, 100)     # picked by the test suite

_held: dict[int, socket.socket] = {}


def reserve_domain_id(first: int = RUN_DOMAINS[0], last: int = RUN_DOMAINS[1]) -> int:
    """The least recently used free domain id in [first, last] (one this process does not hold
    yet either), held until `release_domain_id` or exit."""
    for domain in sorted(range(first, last + 1), key=lambda d: (_last_used_s(d), d)):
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
    _mark_used(domain)
    return True


def release_domain_id(domain: int) -> None:
    """Give `domain` back (a no-op when this process does not hold it)."""
    sock = _held.pop(domain, None)
    if sock is not None:
        _mark_used(domain)
        sock.close()


def _marker(domain: int) -> Path:
    return Path(tempfile.gettempdir()) / f"metro_ato-domain-{PORT_BASE + domain}"


def _last_used_s(domain: int) -> float:
    """When `domain` was last reserved or released on this machine (0: never)."""
    try:
        return _marker(domain).stat().st_mtime_ns / 1e9
    except OSError:
        return 0.0


def _mark_used(domain: int) -> None:
    """Stamp the domain's marker with the time now, to the nanosecond (the file system's own
    clock for a touch advances only every few milliseconds: two uses within one tick would
    tie)."""
    now_ns = time.time_ns()
    try:
        _marker(domain).touch()
        os.utime(_marker(domain), ns=(now_ns, now_ns))
    except OSError:
        pass            # an unwritable temporary directory only loses the ordering
