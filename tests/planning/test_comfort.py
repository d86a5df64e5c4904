"""The comfort headroom of a tracked plan (planning.headroom: caps, the average-jerk term of
the fitness) and the one cell accounting of the line the planners and the reference share."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from metro_ato.control.reference import profile_energy_j
from metro_ato.io import load_interval, load_train
from metro_ato.metrics import average_jerk_mps3 as run_average_jerk
from metro_ato.model.dynamics import cell_mean_line_resistance_n, gradient_force_n
from metro_ato.planning import Penalties, PlanningProblem, plan
from metro_ato.planning.fitness import average_jerk_mps3, average_jerk_penalty_j, score
from metro_ato.planning.headroom import comfort_caps, peak_accelerations, tracking_problem

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"
BEIJING = "ttobench:CN_Beijing_Subway"


@pytest.fixture(scope="module")
def section_2():
    """Yizhuang 2 -> 3: the gradient changes from +2 to -20.4 per mille 34 m after the start."""
    return load_train(BEIJING), load_interval(YIZHUANG, 2, 3)


def test_a_cell_across_a_gradient_change_books_the_length_weighted_gradient(section_2):
    train, line = section_2
    edges = np.array([0.0, 29.9, 39.9, 39.9, 60.0])
    static, quad = cell_mean_line_resistance_n(train, line, edges)
    g = [float(gradient_force_n(train, line, float(x))) for x in (30.0, 35.0)]
    assert static[1] == pytest.approx((4.1 * g[0] + 5.9 * g[1]) / 10.0, rel=1e-9)
    assert static[2] == pytest.approx(g[1])          # a zero-length cell: the value there
    assert static[0] == pytest.approx(g[0]) and np.all(quad == 0.0)   # no tunnel here


def test_the_reference_energy_of_a_plan_is_the_planners_own(section_2):
    """The reference (control.reference.profile_energy_j, Table 9's benchmark) books a plan
    as the planner did: the same energy, where the gradient at the cell start was 3 % off."""
    train, line = section_2
    result = plan(PlanningProblem(train, line, 153.9, braking_share=0.9,
                                  speed_margin_mps=0.2), "rr-abc",
                  rng=np.random.default_rng(1), budget=600)
    assert profile_energy_j(result.profile, train, line) == pytest.approx(result.energy_j,
                                                                           rel=1e-6)


def test_the_average_jerk_term_reads_the_plan_as_the_run_metric_does(problem_150, plans_150):
    result = plans_150["rr-abc"]
    profile = result.profile
    bounded = replace(problem_150, penalties=Penalties(max_average_jerk_mps3=0.04))
    batch = score(bounded, result.x[None, :]).batch
    measured = average_jerk_mps3(batch.a_mps2, bounded.trip_time_s)[0]
    assert measured * bounded.trip_time_s == pytest.approx(
        run_average_jerk(profile.t_s, profile.a_mps2) * profile.running_time_s, rel=1e-9)
    pen = Penalties(max_average_jerk_mps3=0.04)
    assert average_jerk_penalty_j(np.array([0.0359]), pen, 1.0)[0] == 0.0
    assert average_jerk_penalty_j(np.array([0.04]), pen, 1.0)[0] == pytest.approx(10.0)
    assert np.all(average_jerk_penalty_j(np.array([1.0]), Penalties(), 1.0) == 0.0)
    plain = score(problem_150, result.x[None, :]).fitness_j[0]
    with_term = score(bounded, result.x[None, :]).fitness_j[0]
    assert (with_term > plain) == (measured > 0.9 * 0.04)


def test_comfort_caps_bound_the_least_variation_and_leave_the_timetable_feasible():
    """Yizhuang 4 -> 5 at 1.05 x its minimum: 2 a + b of the train's own peaks is above
    f J T_D, so both are capped by one factor; a target no plan can meet at that trip time is
    reported out of reach, at the smallest factor whose minimum running time still fits."""
    train, line = load_train(BEIJING), load_interval(YIZHUANG, 4, 5)
    base = PlanningProblem(train, line, 1e6, braking_share=0.9, speed_margin_mps=0.2)
    trip = round(1.05 * base.track.minimum_running_time_s, 2)
    problem = tracking_problem(replace(base, trip_time_s=trip))
    a0, b0 = peak_accelerations(problem)
    f = problem.penalties.comfort_free_fraction
    caps = comfort_caps(problem, 0.04)
    assert caps.factor < 1.0 and caps.reachable
    assert caps.acceleration_mps2 == pytest.approx(caps.factor * a0)
    assert 2 * caps.acceleration_mps2 + caps.deceleration_mps2 <= f * 0.04 * trip + 1e-9
    capped = tracking_problem(replace(base, trip_time_s=trip), 0.04)
    assert capped.max_acceleration_mps2 == caps.acceleration_mps2
    assert capped.penalties.max_average_jerk_mps3 == 0.04
    assert capped.track.minimum_running_time_s <= trip
    a1, b1 = peak_accelerations(capped)
    assert a1 <= caps.acceleration_mps2 + 1e-9 and b1 <= caps.deceleration_mps2 + 1e-9

    strict = comfort_caps(problem, 0.01)
    assert not strict.reachable and strict.factor > f * 0.01 * trip / (2 * a0 + b0)
    tighter = replace(problem, max_acceleration_mps2=(strict.factor - 0.01) * a0,
                      max_deceleration_mps2=(strict.factor - 0.01) * b0)
    assert tighter.track.minimum_running_time_s > trip
    assert math.isclose(strict.least_average_jerk_mps3 * trip, strict.factor * (2 * a0 + b0))
