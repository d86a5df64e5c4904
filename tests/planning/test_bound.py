"""The certified lower bound: every profile planned on the grid is a feasible point of its
relaxation, so the bound lies below every method's energy; and it is tight."""
from __future__ import annotations

import numpy as np

from metro_ato.planning import PlanningProblem, plan
from metro_ato.planning.bound import _Relaxation, lower_bound


def _own_time_problem(problem, result):
    """The problem at the profile's own running time when it runs late (a late profile
    does not meet T_D, so the bound at T_D need not hold for it)."""
    t = max(problem.trip_time_s, result.running_time_s)
    return PlanningProblem(problem.vehicle, problem.line, t, speed_limit=problem.speed_limit,
                           start_speed_mps=problem.start_speed_mps,
                           end_speed_mps=problem.end_speed_mps)


def test_every_planned_profile_satisfies_the_relaxation(plans_150, problem_150):
    for method in ("rr-abc", "abc", "ga"):   # the DP and cruise profiles: test_optimal
        r = plans_150[method]
        relax = _Relaxation(_own_time_problem(problem_150, r))
        e = 0.5 * r.profile.v_mps ** 2
        assert relax.violation(e) <= 1e-9, method


def test_a_late_profile_violates_the_time_row(plans_150, problem_150):
    # The check can fail: a profile running 2 s over T_D is outside the relaxation.
    r = plans_150["optimal"]
    late = PlanningProblem(problem_150.vehicle, problem_150.line, r.running_time_s - 2.0)
    assert _Relaxation(late).violation(0.5 * r.profile.v_mps ** 2) > 1.0


def test_bound_below_the_optimum_and_tight(qingdao):
    vehicle, line, _ = qingdao
    problem = PlanningProblem(vehicle, line, 153.0)
    r = plan(problem, "optimal")
    assert r.lower_bound_j <= r.energy_j <= r.lower_bound_j * 1.01
    # A tighter trip time gives a higher bound (the time row binds).
    tighter = lower_bound(PlanningProblem(vehicle, line, 152.0), seeds=[0.5 * r.profile.v_mps ** 2])
    assert tighter.energy_j > r.lower_bound_j


def test_bound_with_tracking_headroom(qingdao):
    vehicle, line, _ = qingdao
    problem = PlanningProblem(vehicle, line, 158.0, traction_share=0.9, braking_share=0.9,
                              speed_margin_mps=1.0)
    r = plan(problem, "optimal")
    assert r.lower_bound_j <= r.energy_j <= r.lower_bound_j * 1.01
    heur = plan(problem, "rr-abc", rng=np.random.default_rng(2), budget=400)
    late = PlanningProblem(problem.vehicle, problem.line,
                           max(problem.trip_time_s, heur.running_time_s), traction_share=0.9,
                           braking_share=0.9, speed_margin_mps=1.0)
    assert _Relaxation(late).violation(0.5 * heur.profile.v_mps ** 2) <= 1e-9
