"""The allocation on synthetic convex curves (no planner): the closed-form optimum of
E_i(T) = a_i + b_i / (T - c_i), the baselines' rules, windows, least lateness."""
import math

import numpy as np
import pytest

from metro_ato.errors import ParameterError
from metro_ato.journey.allocation import Boundary, allocate
from metro_ato.journey.curves import CurvePoint, SectionCurve
from metro_ato.journey.model import TimingPoint

# (a [J], b [J s], c [s], T_min [s]) of three legs: E falls as the leg gets more time
LEGS = [(2e7, 4e8, 60.0, 80.0), (1e7, 1.5e9, 90.0, 120.0), (3e7, 2e8, 40.0, 55.0)]


def curve(a, b, c, t_min, n=400, t_max_factor=1.6):
    times = np.linspace(t_min, t_min * t_max_factor, n)
    points = tuple(CurvePoint(t, t, a + b / (t - c), math.nan) for t in times)
    return SectionCurve(t_min, points, "synthetic")


def stops(n_legs, end_time, dwell=30.0, **windows):
    out = []
    for b in range(n_legs + 1):
        arrival = windows.get(f"arrival{b}", TimingPoint(0.0))
        departure = windows.get(f"departure{b}", TimingPoint(0.0))
        if b == n_legs:
            arrival = TimingPoint(0.0, end_time, end_time)
        out.append(Boundary(f"stop {b}", arrival, departure,
                            dwell if 0 < b < n_legs else 0.0))
    return out


def closed_form(total_running_s):
    """T_i = c_i + sqrt(b_i / lambda) with sum T_i = total (equal marginals b/(T-c)^2)."""
    b = np.array([leg[1] for leg in LEGS])
    c = np.array([leg[2] for leg in LEGS])
    root = np.sum(np.sqrt(b)) / (total_running_s - np.sum(c))
    return c + np.sqrt(b) / root


def test_optimal_matches_the_closed_form_and_equalises_marginals():
    curves = [curve(*leg) for leg in LEGS]
    running = 1.1 * sum(leg[3] for leg in LEGS)
    alloc = allocate(curves, stops(3, running + 60.0), "optimal")
    expected = closed_form(running)
    assert np.all(expected >= [leg[3] for leg in LEGS])  # interior optimum
    np.testing.assert_allclose(alloc.running_time_s, expected, atol=0.2)
    assert alloc.arrival_s[-1] == pytest.approx(running + 60.0, abs=1e-6)
    np.testing.assert_allclose(alloc.dwell_s[1:3], 30.0)
    marginals = [c.marginal_j_per_s(t - 1e-6) for c, t in zip(curves, alloc.running_time_s)]
    assert max(marginals) - min(marginals) <= 0.02 * abs(np.mean(marginals))
    assert not alloc.misses


def test_optimal_beats_both_baselines_on_the_same_curves():
    curves = [curve(*leg) for leg in LEGS]
    end = 1.08 * sum(leg[3] for leg in LEGS) + 60.0
    energy = {rule: allocate(curves, stops(3, end), rule).total_predicted_energy_j
              for rule in ("optimal", "proportional", "uniform")}
    assert energy["optimal"] < energy["proportional"]
    assert energy["optimal"] < energy["uniform"]


def test_baselines_spread_in_proportion_or_in_equal_seconds():
    curves = [curve(*leg) for leg in LEGS]
    t_min = np.array([leg[3] for leg in LEGS])
    end = 1.08 * t_min.sum() + 60.0
    prop = allocate(curves, stops(3, end), "proportional")
    np.testing.assert_allclose(prop.running_time_s, 1.08 * t_min)
    uni = allocate(curves, stops(3, end), "uniform")
    np.testing.assert_allclose(uni.running_time_s - t_min, 0.08 * t_min.sum() / 3)
    assert prop.arrival_s[-1] == pytest.approx(end) and uni.arrival_s[-1] == pytest.approx(end)


def test_a_binding_intermediate_window_is_met():
    curves = [curve(*leg) for leg in LEGS]
    end = 1.1 * sum(leg[3] for leg in LEGS) + 60.0
    free = allocate(curves, stops(3, end), "optimal")
    latest = free.arrival_s[1] - 3.0
    tight = allocate(curves, stops(3, end, arrival1=TimingPoint(0.0, None, latest)), "optimal")
    assert tight.arrival_s[1] <= latest + 1e-6
    assert tight.total_predicted_energy_j > free.total_predicted_energy_j
    assert tight.arrival_s[-1] == pytest.approx(end)


def test_unmeetable_windows_give_the_least_lateness_then_the_least_energy():
    curves = [curve(*leg) for leg in LEGS]
    t_min = sum(leg[3] for leg in LEGS)
    end = t_min + 60.0 - 12.5   # 12.5 s short of the fastest run
    alloc = allocate(curves, stops(3, end), "optimal")
    assert [m.kind for m in alloc.misses] == ["late"]
    assert alloc.misses[0].by_s == pytest.approx(12.5, abs=1e-4)
    assert "arrival at stop 3: late by 12.50 s" in alloc.misses[0].describe()
    np.testing.assert_allclose(alloc.running_time_s, [leg[3] for leg in LEGS], atol=1e-4)


def test_the_start_waits_for_its_earliest_departure():
    curves = [curve(*leg) for leg in LEGS]
    end = 1.1 * sum(leg[3] for leg in LEGS) + 100.0
    b = stops(3, end, departure0=TimingPoint(0.0, 40.0, None))
    alloc = allocate(curves, b, "optimal")
    assert alloc.departure_s[0] == pytest.approx(40.0, abs=1e-6)


def test_bad_rule_names_the_rules():
    curves = [curve(*leg) for leg in LEGS]
    with pytest.raises(ParameterError, match="one of optimal, proportional, uniform.*"
                       "did you mean 'optimal'"):
        allocate(curves, stops(3, 500.0), "optimum")


def test_hull_drops_points_above_it():
    points = tuple(CurvePoint(t, t, e, math.nan) for t, e in
                   [(10, 100.0), (11, 95.0), (12, 80.0), (13, 78.0), (14, 70.0)])
    hull = SectionCurve(10.0, points, "synthetic")
    assert list(hull.hull_time_s) == [10, 12, 14]
    assert hull.energy_at(11.0) == pytest.approx(90.0)
