"""The exact optimum: an oracle for every heuristic, monotone in the trip time, converged."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.planning import PlanningProblem, plan


def test_optimum_is_never_worse_than_any_heuristic(plans_150, qingdao):
    vehicle, line, _ = qingdao
    for method in ("rr-abc", "abc", "ga", "cruise"):
        r = plans_150[method]
        # Compare at the heuristic's own running time (it may be a little early or late).
        same_time = plan(PlanningProblem(vehicle, line, r.running_time_s), "optimal",
                         certify=False)   # the bound: test_bound.py
        assert same_time.energy_j <= r.energy_j * (1 + 1e-4), method


def test_energy_falls_as_trip_time_grows(qingdao):
    vehicle, line, _ = qingdao
    energies = [plan(PlanningProblem(vehicle, line, t), "optimal", certify=False).energy_j
                for t in (146.0, 150.0, 156.0, 165.0)]
    assert all(a > b for a, b in zip(energies, energies[1:]))


def test_optimum_meets_the_time_and_states_its_gap(plans_150, problem_150):
    r = plans_150["optimal"]
    assert r.running_time_s <= problem_150.trip_time_s + 1e-9
    assert problem_150.trip_time_s - r.running_time_s <= 0.05
    assert r.lower_bound_j is not None
    assert r.lower_bound_j <= r.energy_j <= r.lower_bound_j * 1.005
    assert r.success, r.message
    # The polish lowered the DP's energy and used the time the DP left.
    assert r.energy_j <= r.details["dp_energy_j"]
    assert r.running_time_s >= r.details["dp_time_s"] - 1e-9


def test_finer_dp_grid_agrees(problem_150, plans_150):
    fine = plan(problem_150, "optimal", levels=240, certify=False)
    assert fine.energy_j == pytest.approx(plans_150["optimal"].energy_j, rel=5e-4)


def test_coast_mode_saves_against_cruising(plans_150):
    assert plans_150["rr-abc"].energy_j < plans_150["cruise"].energy_j
    assert plans_150["optimal"].energy_j < plans_150["cruise"].energy_j
