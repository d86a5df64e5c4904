"""Contracts over every registered method: realisable, safe, stops, reproducible."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.metrics import traction_energy_j
from metro_ato.planning import METHODS, plan
from tests.planning.resimulate import ENVELOPE_TOLERANCE, resimulate


@pytest.mark.parametrize("method", list(METHODS))
def test_profile_is_realisable_safe_and_stops(method, plans_150, problem_150):
    result = plans_150[method]
    vehicle, line = problem_150.vehicle, problem_150.line
    p = result.profile
    # Under the safety limit everywhere (the limit's own conservative read-out).
    margin = problem_150.track.limit_curve.at(p.s_m) - p.v_mps
    assert margin.min() >= -1e-9, f"{method} crosses the safety limit by {-margin.min():.4f} m/s"
    assert p.v_mps[-1] == pytest.approx(0.0, abs=1e-9)
    assert p.s_m[-1] == pytest.approx(line.length_m)
    run, worst = resimulate(vehicle, line, p)
    assert worst <= 1.0 + ENVELOPE_TOLERANCE, f"{method} needs {worst:.4f} of an envelope"
    # The foundation's simulator reproduces the plan: stop position, time, speeds, energy.
    assert run.s_m[-1] == pytest.approx(line.length_m, abs=0.05)
    assert run.v_mps[-1] == pytest.approx(0.0, abs=0.05)
    assert run.running_time_s == pytest.approx(result.running_time_s, rel=2e-3)
    v_at = np.interp(p.s_m, run.s_m, run.v_mps)
    assert np.max(np.abs(v_at - p.v_mps)) < 0.1
    energy = traction_energy_j(run.s_m, run.traction_n)
    assert energy == pytest.approx(result.energy_j, rel=3e-3)
    assert result.energy_j == pytest.approx(traction_energy_j(p.s_m, result.traction_n))


@pytest.mark.parametrize("method", ["rr-abc", "abc", "ga", "cruise"])
def test_heuristics_meet_time_and_comfort(method, plans_150):
    result = plans_150[method]
    assert result.success, result.message
    assert abs(result.time_error_s) <= 1.0
    assert result.peak_jerk_mps3 <= 1.0


@pytest.mark.parametrize("method", ["rr-abc", "abc", "ga"])
def test_same_seed_same_result_and_seeds_matter(method, problem_150):
    a = plan(problem_150, method, rng=np.random.default_rng(11), budget=300)
    b = plan(problem_150, method, rng=np.random.default_rng(11), budget=300)
    c = plan(problem_150, method, rng=np.random.default_rng(12), budget=300)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun and a.history == b.history
    assert not np.array_equal(a.x, c.x)
    assert a.nfev == 300 and b.nfev == 300
    assert all(0.0 <= x <= 1.0 for x in a.x)


def test_history_is_monotone_and_within_budget(plans_150):
    for method in ("rr-abc", "abc", "ga"):
        hist = plans_150[method].history
        nfev = [h[0] for h in hist]
        best = [h[1] for h in hist]
        assert nfev == sorted(nfev) and nfev[-1] <= plans_150[method].nfev
        assert all(b2 <= b1 for b1, b2 in zip(best, best[1:]))
        assert best[-1] == pytest.approx(plans_150[method].fun)


def test_profile_round_trips_through_speed_profile(plans_150):
    from metro_ato.profile import SpeedProfile
    p = plans_150["rr-abc"].profile
    again = SpeedProfile.from_arrays(p.as_dict())
    np.testing.assert_array_equal(again.v_mps, p.v_mps)
    np.testing.assert_array_equal(again.mode, p.mode)


@pytest.mark.parametrize("method", ["rr-abc", "abc", "ga"])
def test_plan_many_equals_one_plan_per_seed(method, problem_150):
    from metro_ato.planning.batch import plan_many
    many = plan_many(problem_150, method, [11, 12], budget=240)
    for seed, r in zip((11, 12), many):
        alone = plan(problem_150, method, rng=np.random.default_rng(seed), budget=240)
        assert r.fun == alone.fun and np.array_equal(r.x, alone.x) and r.nfev == alone.nfev
