"""The comfort LP (planning.comfort): the least-work grid path within an average-jerk budget
(on the variation the train has, its force unable to step with the line's resistance) and a
peak jerk, on time, and plan_for_tracking's use of it where the comfort plans are late or
over the budget."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.io import load_interval, load_train
from metro_ato.planning import PlanningProblem, plan
from metro_ato.planning.comfort import (
    COMFORT_METHOD,
    comfort_path,
    peak_jerk_mps3,
    resistance_steps_mps2,
    train_variation_mps2,
    variation_mps2,
    variation_with_steps_mps2,
)
from metro_ato.planning.dynamic_program import path_totals
from metro_ato.planning.headroom import PLAN_TIME_TOLERANCE_S, plan_for_tracking, tracking_problem

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"
HEADROOM = dict(braking_share=0.9, speed_margin_mps=0.2)


@pytest.fixture(scope="module")
def tight() -> PlanningProblem:
    """Yizhuang 12 -> 13 at 1.05 x T_min, the comfort headroom's problem."""
    train = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval(YIZHUANG, 12, 13)
    t_min = PlanningProblem(train, line, 1e6, **HEADROOM).track.minimum_running_time_s
    return tracking_problem(PlanningProblem(train, line, round(1.05 * t_min, 2), **HEADROOM),
                            0.04)


def test_the_path_meets_the_time_the_budget_the_peak_and_the_service_curve(tight):
    track, ds = tight.track, tight.track.ds_m
    budget = 0.036 * tight.trip_time_s
    path = comfort_path(tight, budget, 0.9)
    assert path.within_budget
    assert path.time_s <= tight.trip_time_s + 1e-6
    assert path.time_s == pytest.approx(tight.trip_time_s, abs=0.05)
    assert variation_mps2(path.e, ds) <= budget + 1e-9
    assert peak_jerk_mps3(path.e, ds) <= 0.9 + 1e-9
    assert np.all(path.e <= track.service_curve_e + 1e-9)
    energy, time = path_totals(track, path.e)
    assert float(energy) == pytest.approx(path.energy_j) and float(time) == pytest.approx(
        path.time_s)
    # the comfort costs energy against the optimum without it, but not much here
    best = plan(tight, "optimal", certify=False)
    assert best.energy_j < path.energy_j < 1.05 * best.energy_j


def test_steps_onto_the_budget_are_taken_although_the_lp_meets_it_to_its_tolerance():
    # Yizhuang 2 -> 3 at 1.05 x T_min: the LP's best steps end on the budget, met by the
    # solver to about 3e-7 m/s^2; refused as over it, the path stalled at 54.3 MJ
    train = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval(YIZHUANG, 2, 3)
    t_min = PlanningProblem(train, line, 1e6, **HEADROOM).track.minimum_running_time_s
    problem = tracking_problem(PlanningProblem(train, line, round(1.05 * t_min, 2),
                                               **HEADROOM), 0.04)
    pen = problem.penalties
    budget = pen.comfort_free_fraction * pen.max_average_jerk_mps3 * problem.trip_time_s
    path = comfort_path(problem, budget, pen.comfort_free_fraction * pen.max_jerk_mps3)
    assert path.within_budget and variation_mps2(path.e, problem.track.ds_m) <= budget
    best = plan(problem, "optimal", certify=False)
    assert best.energy_j < path.energy_j < 1.05 * best.energy_j


def test_a_budget_no_path_can_meet_is_reported_with_the_least_variation_found(tight):
    path = comfort_path(tight, 0.2, 0.9)
    assert not path.within_budget
    assert path.variation_mps2 > 0.2
    assert path.time_s <= tight.trip_time_s + 1e-6


def test_plan_for_tracking_takes_the_comfort_lp_where_the_comfort_plans_are_late():
    train = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval(YIZHUANG, 12, 13)
    t_min = PlanningProblem(train, line, 1e6, **HEADROOM).track.minimum_running_time_s
    raw = PlanningProblem(train, line, round(1.05 * t_min, 2), **HEADROOM)
    late = plan(tracking_problem(raw, 0.04), "rr-abc", rng=np.random.default_rng(1))
    assert abs(late.time_error_s) > PLAN_TIME_TOLERANCE_S      # why the LP is asked here
    tracked = plan_for_tracking(raw, "rr-abc", 1)
    assert tracked.comfortable and tracked.result.method == COMFORT_METHOD
    assert tracked.result.profile.meta["method"] == COMFORT_METHOD
    assert abs(tracked.result.time_error_s) <= PLAN_TIME_TOLERANCE_S
    assert tracked.result.avg_jerk_mps3 <= 0.04


def _path(a_cells: list[float], e0: float = 50.0) -> np.ndarray:
    return np.concatenate(([e0], e0 + np.cumsum(np.asarray(a_cells) * 10.0)))


def test_the_train_variation_counts_a_regulated_step_twice_and_a_held_force_once():
    # four 10 m cells, the resistance 0.02 m/s^2 higher from the third on
    dr = np.array([0.0, 0.02, 0.0])
    held = _path([0.1, 0.1, 0.08, 0.08])       # the force held across the step
    cruise = _path([0.0, 0.0, 0.0, 0.0])       # the speed held: the force steps
    assert variation_mps2(held, 10.0) == pytest.approx(0.02)
    assert variation_with_steps_mps2(held, 10.0, dr) == pytest.approx(0.02)
    assert variation_mps2(cruise, 10.0) == 0.0
    assert variation_with_steps_mps2(cruise, 10.0, dr) == pytest.approx(0.04)
    flat = 50.0 + np.linspace(0.0, 1.0, 5) ** 2   # no steps: the plan's own variation
    assert variation_with_steps_mps2(flat, 10.0, np.zeros(3)) == pytest.approx(
        variation_mps2(flat, 10.0))


def test_the_steps_are_the_files_sections_and_a_vertical_curve_has_none():
    """On the gradient sections as stored the steps are the cell means' changes (a step
    inside a cell shares itself between the cell's two ends); a vertical curve changes the
    resistance linearly, which a lagged force follows: no step."""
    train = load_train("ttobench:CH_Stadler_FLIRT_TPF")
    stepped = load_interval("ttobench:CH_Stadelhofen_Altstetten", 0, 1)
    track = PlanningProblem(train, stepped, 120.0).track
    e = np.full(track.n_cells + 1, 100.0)
    n = track.n_cells
    dr = resistance_steps_mps2(track, e)
    assert np.abs(dr).sum() > 1.0
    assert dr == pytest.approx(np.diff(track.static[:n] + track.quad[:n] * 200.0), abs=1e-12)
    curved = PlanningProblem(train, stepped.with_vertical_curves(3000.0), 120.0).track
    assert np.abs(resistance_steps_mps2(curved, e)).max() < 1e-12
    # on a real section the train's variation is never below the plan's
    e = np.minimum(track.ceiling_e, track.service_curve_e)
    assert train_variation_mps2(track, e) >= variation_mps2(e, track.ds_m) - 1e-12


def test_the_comfort_path_keeps_the_trains_variation_within_the_budget(tight):
    budget = 0.036 * tight.trip_time_s
    path = comfort_path(tight, budget, 0.9)
    assert path.within_budget
    assert train_variation_mps2(tight.track, path.e) <= budget + 1e-9
    assert path.variation_mps2 == pytest.approx(train_variation_mps2(tight.track, path.e))
