"""Shared planning fixtures: problems and one plan per method (computed once per session)."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.planning import METHODS, PlanningProblem, plan

TEST_BUDGET = 900


@pytest.fixture(scope="session")
def problem_150(qingdao):
    vehicle, line, _ = qingdao
    return PlanningProblem(vehicle, line, 150.0)


@pytest.fixture(scope="session")
def plans_150(problem_150):
    return {m: plan(problem_150, m, rng=np.random.default_rng(7), budget=TEST_BUDGET)
            for m in METHODS}
