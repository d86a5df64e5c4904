"""Domain ids are held per process and reused least recently used first, so that a run does not
land on the id a killed run's ghost participants still hold in discovery."""
from __future__ import annotations

import subprocess
import sys

from metro_ato.launch import isolation
from tests.conftest import REPO

# ids beyond the ones runs and tests use: no DDS starts here, only the reservation ports are bound
FIRST, LAST = 200, 204


def test_a_released_id_is_taken_again_only_after_the_other_free_ones():
    taken = []
    for _ in range(LAST - FIRST + 1):
        domain = isolation.reserve_domain_id(FIRST, LAST)
        taken.append(domain)
        isolation.release_domain_id(domain)
    assert sorted(taken) == list(range(FIRST, LAST + 1)), taken
    again = isolation.reserve_domain_id(FIRST, LAST)
    isolation.release_domain_id(again)
    assert again == taken[0]


def test_an_id_held_by_another_process_is_skipped():
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from metro_ato.launch import isolation; "
         f"assert isolation.try_reserve_domain_id({LAST}); print('held', flush=True); "
         "sys.stdin.read()"], cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert not isolation.try_reserve_domain_id(LAST)
        held = [isolation.reserve_domain_id(FIRST, LAST) for _ in range(LAST - FIRST)]
        assert LAST not in held and len(set(held)) == LAST - FIRST
        for domain in held:
            isolation.release_domain_id(domain)
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    assert isolation.try_reserve_domain_id(LAST)
    isolation.release_domain_id(LAST)
