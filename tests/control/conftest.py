"""Fixtures of the tracking tests: the Qingdao scenario and its 153 s coast reference, built
once per session. tests/plant defines the same fixtures again (tests/plant/conftest.py): the
reference is kept here, so that a worker running both folders builds it once."""
from __future__ import annotations

import pytest

from metro_ato.control.reference import coast_reference


@pytest.fixture(scope="session")
def scenario(qingdao):
    """(vehicle, line, limits) of the default Qingdao interval (the session's `qingdao`)."""
    return qingdao


_BUILT: dict = {}  # name -> value (tests/plant defines the same fixtures again)


def _once(name: str, build):
    if name not in _BUILT:
        _BUILT[name] = build()
    return _BUILT[name]


@pytest.fixture(scope="session")
def reference_153(scenario):
    vehicle, line, limits = scenario
    return _once("reference_153",
                 lambda: coast_reference(vehicle, line, 153.0, limit=limits.safety))


@pytest.fixture(scope="session")
def planned_147(scenario):
    """The node graph's default plan: RR-ABC (seed 1) for 147 s, headroom (1, 0.9, 0.2)."""
    import numpy as np

    from metro_ato.planning.api import plan
    from metro_ato.planning.problem import PlanningProblem

    vehicle, line, _ = scenario
    problem = PlanningProblem(vehicle, line, 147.0, traction_share=1.0, braking_share=0.9,
                              speed_margin_mps=0.2)
    return plan(problem, method="rr-abc", rng=np.random.default_rng(1)).profile
