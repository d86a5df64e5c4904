"""Comfort braking (planning.bridging): a short plateau of the service curve between two
descents is bridged by one constant deceleration, and a section whose comfort plan runs late
is planned on time, and comfortably, under it."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.io import load_interval, load_train
from metro_ato.metrics import average_jerk_mps3
from metro_ato.planning import PlanningProblem
from metro_ato.planning.bridging import bridge_plateaus
from metro_ato.planning.headroom import PLAN_TIME_TOLERANCE_S, plan_for_tracking

DS_M = 10.0


def _stepped_curve(plateau_cells: int) -> np.ndarray:
    """E over a grid: 20 m/s, descent A at 0.8 m/s^2 onto 14.97 m/s, a plateau of
    `plateau_cells`, descent B at 0.8 m/s^2 to the stop."""
    high, low, d = 200.0, 112.0, 0.8
    a_cells = int(round((high - low) / (d * DS_M)))
    b_cells = int(np.ceil(low / (d * DS_M)))
    curve = [high] * 20 + [high - d * DS_M * i for i in range(1, a_cells)]
    curve += [low] * (plateau_cells + 1)
    curve += [max(low - d * DS_M * i, 0.0) for i in range(1, b_cells + 1)]
    return np.array(curve)


def test_a_short_plateau_is_bridged_by_one_deceleration_under_the_curve():
    curve = _stepped_curve(plateau_cells=4)
    bridged = bridge_plateaus(curve, DS_M, 0.7)
    assert np.all(bridged <= curve + 1e-12) and bridged[-1] == curve[-1]
    assert np.all(bridged >= 0.0)
    decel = -np.diff(bridged) / DS_M
    braking = decel > 0.2
    first = int(np.argmax(braking))
    # one brake from its onset to the stop: the deceleration never eases off on the way
    assert np.all(braking[first:])
    assert np.all(np.diff(decel[first:]) >= -1e-9)
    assert np.max(np.abs(bridged - curve)) > 1.0   # the plateau is gone, not left as it was


def test_a_long_plateau_is_left_as_it_is():
    curve = _stepped_curve(plateau_cells=40)
    assert np.array_equal(bridge_plateaus(curve, DS_M, 0.7), curve)
    assert not np.array_equal(bridge_plateaus(curve, DS_M, 0.2), curve)


def test_bridging_is_set_by_the_problem_and_checked():
    train, line = load_train("ttobench:CN_Beijing_Subway"), load_interval(
        "ttobench:CN_Songjiazhuang_Yizhuang", 12, 13)
    plain = PlanningProblem(train, line, 100.0, braking_share=0.9, speed_margin_mps=0.2)
    bridged = PlanningProblem(train, line, 100.0, braking_share=0.9, speed_margin_mps=0.2,
                              bridge_ratio=0.7)
    assert np.all(bridged.track.service_curve_e <= plain.track.service_curve_e + 1e-12)
    assert np.any(bridged.track.service_curve_e < plain.track.service_curve_e - 1.0)
    with pytest.raises(ValueError, match="bridge_ratio"):
        PlanningProblem(train, line, 100.0, bridge_ratio=1.5)


def test_a_section_whose_comfort_plan_is_late_is_planned_on_time_bridged():
    """Yizhuang 0 -> 1 at 1.05 x T_min (a held-out evaluation case of
    scripts/bench_lines_tracking.py): the unbridged comfort plan runs late; the bridged one is
    on time, and ATSMC+DOB's run on it meets the 0.04 m/s^3 jerk target."""
    from metro_ato.control import make_controller, run_closed_loop
    from metro_ato.plant import PlantParams, TrainPlant
    from metro_ato.safety import compute_safety_limits

    train = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 0, 1)
    headroom = dict(braking_share=0.9, speed_margin_mps=0.2)
    t_min = PlanningProblem(train, line, 1e6, **headroom).track.minimum_running_time_s
    tracked = plan_for_tracking(PlanningProblem(train, line, round(1.05 * t_min, 2),
                                                **headroom), "rr-abc", 1)
    profile = tracked.result.profile
    assert tracked.comfortable and tracked.problem.bridge_ratio is not None
    assert abs(tracked.result.time_error_s) <= PLAN_TIME_TOLERANCE_S
    assert average_jerk_mps3(profile.t_s, profile.a_mps2) <= 0.9 * 0.04
    limits = compute_safety_limits(train, line)
    plant = TrainPlant(train, line, PlantParams(delay_s=0.5, lag_s=0.1), limits=limits)
    ctrl = make_controller("atsmc-dob", 0.5, 0.1, envelope=plant.nominal_tables)
    summary = run_closed_loop(profile, ctrl, plant, limit=limits.safety).summary()
    assert summary["stopped"] and summary["atp_interventions"] == 0
    assert summary["avg_jerk_mps3"] <= 0.04
    assert abs(summary["arrival_time_error_s"]) <= 0.5 and abs(summary["stop_error_m"]) <= 0.1
