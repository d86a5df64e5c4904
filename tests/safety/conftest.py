"""Fixtures of the tracking tests: the Qingdao scenario and its 153 s coast reference,
built once per session (the reference takes ~2 s)."""
from __future__ import annotations

import pytest

from metro_ato.control.reference import coast_reference
from metro_ato.io import load_interval, load_train
from metro_ato.safety import compute_safety_limits


@pytest.fixture(scope="session")
def scenario():
    vehicle, line = load_train(), load_interval()
    return vehicle, line, compute_safety_limits(vehicle, line)


@pytest.fixture(scope="session")
def reference_153(scenario):
    vehicle, line, limits = scenario
    return coast_reference(vehicle, line, 153.0, limit=limits.safety)
