"""The penalties of Eq. 15 and 17 really enforce |T_error| <= T_E and jerk <= J_d."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.planning import Penalties, PlanningProblem, plan
from metro_ato.planning.decoding import Encoding
from metro_ato.planning.fitness import comfort_penalty_j, punctuality_penalty_j, score


def test_penalty_shapes():
    pen = Penalties()
    e_ref = 1.0
    assert punctuality_penalty_j(np.array([0.0]), pen, e_ref)[0] == 0.0
    assert punctuality_penalty_j(np.array([6.0]), pen, e_ref)[0] == pytest.approx(10.0)
    assert punctuality_penalty_j(np.array([-6.0]), pen, e_ref)[0] == pytest.approx(10.0)
    assert punctuality_penalty_j(np.array([1.0]), pen, e_ref)[0] < 0.1
    assert comfort_penalty_j(np.array([0.89]), pen, e_ref)[0] == 0.0
    assert comfort_penalty_j(np.array([1.0]), pen, e_ref)[0] == pytest.approx(10.0)
    huge = punctuality_penalty_j(np.array([600.0, 6000.0]), pen, e_ref)
    assert np.all(np.isfinite(huge)) and huge[1] > huge[0]  # stays ordered


def test_violations_cost_more_than_any_energy_saving(problem_150, plans_150):
    """A candidate beyond T_E or J_d is worse than every candidate within both limits: the
    penalty at the limit (10 E_ref) exceeds the largest possible energy difference."""
    rng = np.random.default_rng(5)
    dim = Encoding.for_track(problem_150.track).dim
    near = plans_150["rr-abc"].x + rng.normal(0.0, 0.08, (600, dim))
    u = np.clip(np.vstack([near, rng.random((200, dim))]), 0.0, 1.0)
    scored = score(problem_150, u)
    b = scored.batch
    err = np.abs(problem_150.trip_time_s - b.time_s)
    inside = (err <= 3.0) & (b.peak_jerk_mps3 <= 0.9) & ~b.stalled
    outside = (err > 6.0) | (b.peak_jerk_mps3 > 1.0)
    assert inside.any() and outside.any()
    assert scored.fitness_j[outside].min() > scored.fitness_j[inside].max()


def test_optimiser_keeps_time_only_because_of_the_penalty(qingdao):
    vehicle, line, _ = qingdao
    on = plan(PlanningProblem(vehicle, line, 153.0), "rr-abc", rng=np.random.default_rng(2),
              budget=1200)
    off = plan(PlanningProblem(vehicle, line, 153.0, penalties=Penalties(punctuality_rho=1e-12)),
               "rr-abc", rng=np.random.default_rng(2), budget=1200)
    assert abs(on.time_error_s) <= 1.0
    assert off.time_error_s < -6.0 and off.energy_j < on.energy_j  # late and cheaper


def test_optimiser_keeps_jerk_only_because_of_the_penalty(qingdao):
    """At J_d = 1 m/s^3 the searches rarely want more jerk (it buys little energy here), so
    the test tightens the comfort limit to 0.35 m/s^3. Without the penalty the search does not
    care about jerk: over four seeds some end above the limit (a low jerk limit costs little
    energy on this line, so not all do); with the penalty every seed obeys it."""
    vehicle, line, _ = qingdao
    strict = Penalties(max_jerk_mps3=0.35)
    free = Penalties(max_jerk_mps3=0.35, comfort_rho=1e-12)
    seeds = (3, 4, 5, 6)
    with_pen = [plan(PlanningProblem(vehicle, line, 147.0, penalties=strict), "rr-abc",
                     rng=np.random.default_rng(s), budget=700).peak_jerk_mps3 for s in seeds]
    without = [plan(PlanningProblem(vehicle, line, 147.0, penalties=free), "rr-abc",
                    rng=np.random.default_rng(s), budget=700).peak_jerk_mps3 for s in seeds]
    assert max(with_pen) <= 0.35
    assert max(without) > 0.35
