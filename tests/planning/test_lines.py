"""The planners on lines they were not tuned on: TTOBench sections with their natural trains.

Short sections only (about 100-170 cells), so each case takes about a second; the full study of
every section of every line is scripts/bench_lines.py (BENCHMARKS.md, lines section).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from metro_ato.errors import InfeasibleError
from metro_ato.io import load_interval, load_train
from metro_ato.model.dynamics import gradient_force_n
from metro_ato.model.line import Line, PiecewiseConstant, Station
from metro_ato.planning import PlanningProblem, energy_time_curve, plan
from metro_ato.planning.api import plan_curve, plan_times
from metro_ato.planning.decoding import JERK_RANGE_MPS3, Encoding, decode
from metro_ato.planning.optimal import GAP_TARGET, TIME_TOLERANCE_S
from metro_ato.sweep.scenario import interval

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"
BEIJING = "ttobench:CN_Beijing_Subway"


@pytest.fixture(scope="module")
def beijing():
    return load_train(BEIJING)


def _problem(train, section: int, factor: float, direction: str = "up",
             **kw) -> PlanningProblem:
    line = interval(YIZHUANG, section, section + 1, direction)
    fastest = PlanningProblem(train, line, 1e4, speed_limit="line", **kw)
    t = round(factor * fastest.track.minimum_running_time_s, 1)
    return PlanningProblem(train, line, t, speed_limit="line", **kw)


def _exact_ok(problem: PlanningProblem, result) -> None:
    assert abs(result.running_time_s - problem.trip_time_s) <= TIME_TOLERANCE_S
    assert result.lower_bound_j <= result.energy_j <= result.lower_bound_j * (1 + GAP_TARGET)
    assert result.success, result.message


@pytest.mark.parametrize("section, factor", [(4, 1.05), (4, 1.30), (1, 1.15)])
def test_exact_meets_time_and_gap_on_yizhuang(beijing, section, factor):
    problem = _problem(beijing, section, factor)
    _exact_ok(problem, plan(problem, "optimal"))


def test_exact_from_standstill_and_crawling_start_on_stadelhofen():
    """Stadelhofen 0 -> 1 at 107.6 s from standstill: within 2 % of ms-eetc's 13,175 kJ (an
    NLP solver); a start and stop at 0.1 m/s costs less (the first metres are not driven)."""
    train = load_train("ttobench:CH_Stadler_FLIRT_TPF", regenerative_braking=False)
    line = load_interval("ttobench:CH_Stadelhofen_Altstetten", 0, 1)
    results = {}
    for v0 in (0.0, 0.1):
        problem = PlanningProblem(train, line, 107.6, speed_limit="line", start_speed_mps=v0,
                                  end_speed_mps=v0)
        results[v0] = plan(problem, "optimal")
        _exact_ok(problem, results[v0])
    assert results[0.0].energy_j / 1e3 <= 13175.0 * 1.02
    assert results[0.0].energy_j > results[0.1].energy_j   # the crawl saves the first metres


def test_exact_from_a_moving_start(beijing):
    """A re-plan from mid-section: the train already runs at 15 m/s at the start."""
    problem = _problem(beijing, 4, 1.15, start_speed_mps=15.0)
    r = plan(problem, "optimal")
    _exact_ok(problem, r)
    assert r.profile.v_mps[0] == pytest.approx(15.0)
    standstill = plan(_problem(beijing, 4, 1.15), "optimal", certify=False)
    assert r.energy_j < standstill.energy_j   # the kinetic energy is already there


def test_start_speed_is_checked_against_the_limit_and_the_brakes(beijing):
    line = load_interval(YIZHUANG, 4, 5)
    with pytest.raises(InfeasibleError, match=r"above the line speed limit 16\.67 m/s"):
        PlanningProblem(beijing, line, 80.0, speed_limit="line", start_speed_mps=20.0).track
    # 16 m/s 20 m before the stop: the train cannot brake in time.
    stub = Line("stub", 20.0, PiecewiseConstant((0.0,), (0.0,)),
                PiecewiseConstant((0.0,), (16.67,)), (Station("a", 0.0), Station("b", 20.0)))
    with pytest.raises(InfeasibleError, match="cannot brake in time"):
        PlanningProblem(beijing, stub, 30.0, speed_limit="line", start_speed_mps=16.0).track
    # 120 m before the stop: between a service braking curve below full braking (a
    # braking_margin < 1, which the heuristics brake along) and the full-braking curve, the
    # exact method plans and the heuristics refuse with the limit.
    near = Line("near", 120.0, PiecewiseConstant((0.0,), (0.0,)),
                PiecewiseConstant((0.0,), (16.67,)), (Station("a", 0.0), Station("b", 120.0)))
    track = PlanningProblem(beijing, near, 30.0, speed_limit="line", braking_margin=0.97).track
    v0 = float(np.sqrt(track.service_curve_e[0] + track.brake_curve_e[0]))
    assert np.sqrt(2 * track.service_curve_e[0]) < v0 < np.sqrt(2 * track.brake_curve_e[0])
    problem = PlanningProblem(beijing, near, 20.0, speed_limit="line", start_speed_mps=v0,
                              braking_margin=0.97)
    assert plan(problem, "optimal", certify=False).profile.v_mps[0] == pytest.approx(v0)
    with pytest.raises(InfeasibleError, match="service braking curve"):
        plan(problem, "rr-abc", rng=np.random.default_rng(1))


def test_energy_time_curve(beijing):
    problem = _problem(beijing, 4, 1.0)
    t_min = problem.track.minimum_running_time_s
    times = [1.05 * t_min, 1.15 * t_min, 1.3 * t_min]
    curve = energy_time_curve(problem, times)
    assert np.all(np.abs(curve.running_time_s - np.array(times)) <= TIME_TOLERANCE_S)
    assert np.all(np.diff(curve.energy_j) < 0)                  # more time, less energy
    assert np.all(curve.lower_bound_j <= curve.energy_j)
    assert np.all(curve.energy_j <= curve.lower_bound_j * (1 + GAP_TARGET))
    hull = curve.lower_hull()
    assert 2 <= len(hull.energy_j) <= 3 and hull.running_time_s[0] == curve.running_time_s[0]
    with pytest.raises(InfeasibleError, match="below the minimum running time"):
        energy_time_curve(problem, [0.9 * t_min])


def test_curve_from_one_sweep(beijing):
    """plan_curve: the DP paths of one sweep spread over the span asked for, the energy
    falling with the time; with multipliers that bracket a narrower span it sweeps once
    (16 multipliers) inside it; plan_times meets each time; every plan shares one Track."""
    problem = _problem(beijing, 4, 1.1)
    t_min = problem.track.minimum_running_time_s
    points = plan_curve(problem, [1.05 * t_min, 1.3 * t_min])
    t = np.array([r.running_time_s for r in points])
    e = np.array([r.energy_j for r in points])
    assert len(points) >= 8 and t[0] < 1.05 * t_min and t[-1] > 1.3 * t_min
    assert np.all(np.diff(t) > 0) and np.all(np.diff(e) < 0)
    assert all(abs(r.time_error_s) < 1e-6 and r.lower_bound_j is None for r in points)
    single = plan(problem.with_trip_time(1.2 * t_min), "optimal", certify=False,
                  polish_path=False)
    assert single.energy_j >= np.interp(single.running_time_s, t, e) * (1 - 1e-3)
    known = [(r.details["multiplier_j_per_s"], r.running_time_s) for r in points]
    inner = plan_curve(problem, [1.1 * t_min, 1.2 * t_min], known)
    assert all(r.nit == 16 for r in inner) and points[0].nit == 32
    assert min(r.running_time_s for r in inner) >= t[t < 1.1 * t_min].max() - 1e-9
    times = [1.1 * t_min, 1.2 * t_min]
    for time_s, result in zip(times, plan_times(problem, times, certify=False)):
        assert abs(result.running_time_s - time_s) <= TIME_TOLERANCE_S and result.success
    assert problem.with_trip_time(99.0).track is problem.track
    again = PlanningProblem(beijing, load_interval(YIZHUANG, 4, 5), 99.0)
    assert again.track.limits is replace(again, start_speed_mps=1.0).track.limits


def test_energy_accounting_agrees_with_an_independent_integration(beijing):
    """Yizhuang 2 -> 3: the gradient changes from +2 to -20.4 per mille 34 m after the start,
    inside a cell crossed at full traction. The planner books each cell's gradient force as its
    mean over the cell (m g times the height gained) and the Davis resistance as its mean
    along the cell; integrated here from the line's own gradient function and the Davis
    resistance at the speeds along each cell (v^2 linear in s), the energy agrees. Sampling the
    gradient at the cell start instead books that cell 600 kJ too high."""
    problem = _problem(beijing, 2, 1.15)
    r = plan(problem, "optimal", certify=False)
    vehicle, line, p = problem.vehicle, problem.line, r.profile
    s, v = p.s_m, p.v_mps
    ds = np.diff(s)
    a = np.diff(v ** 2) / (2 * ds)
    fine = (np.arange(400) + 0.5) / 400
    points = s[:-1, None] + fine[None, :] * ds[:, None]
    grade_mean = gradient_force_n(vehicle, line, points.ravel()).reshape(points.shape).mean(1)
    speeds = np.sqrt(v[:-1, None] ** 2 + fine[None, :] * np.diff(v ** 2)[:, None])
    davis = vehicle.davis.force_n(speeds.ravel()).reshape(speeds.shape).mean(1)
    m_eff = vehicle.effective_mass_kg
    energy = float(np.sum(np.maximum(m_eff * a + davis + grade_mean, 0.0) * ds))
    assert energy == pytest.approx(r.energy_j, rel=1e-4)
    at_start = float(np.sum(np.maximum(m_eff * a + davis + gradient_force_n(
        vehicle, line, s[:-1]), 0.0) * ds))
    assert at_start - energy > 300e3


@pytest.mark.parametrize("section, direction", [(7, "up"), (2, "down")])
def test_rr_abc_near_the_optimum_on_a_held_out_section(beijing, section, direction):
    """Yizhuang 7 -> 8 is not in the tuning set (docs/PLANNING.md); no section run down is,
    and down 11 -> 10 descends at up to 24 per mille to the stop."""
    problem = _problem(beijing, section, 1.15, direction)
    r = plan(problem, "rr-abc", rng=np.random.default_rng(1))
    at = max(problem.trip_time_s, r.running_time_s)
    best = plan(replace(problem, trip_time_s=at), "optimal", certify=False)
    assert r.success, r.message
    assert r.energy_j <= best.energy_j * 1.02
    assert math.isfinite(r.peak_jerk_mps3) and r.peak_jerk_mps3 <= 1.0


def test_a_coast_carried_up_to_the_limit_by_a_descent_brakes_within_its_jerk(beijing):
    """Yizhuang down 11 -> 10 descends at up to 24 per mille onto the stop's braking curve: a
    candidate that coasts down the descent reaches the 80 km/h limit and must start braking
    before the curve bends, with the jerk its gene allows, not at the bend."""
    problem = _problem(beijing, 2, 1.15, "down")
    enc = Encoding.for_track(problem.track)
    u = np.zeros(enc.dim)
    u[0] = 1.0                                   # first piece: up to its limit
    u[enc.n_pieces:2 * enc.n_pieces] = 1.0       # no coast point: the cruise speeds decide
    batch = decode(problem, u)                   # jerk gene 0: j = JERK_RANGE_MPS3[0]
    v = batch.v_mps[0]
    assert np.max(v) == pytest.approx(problem.track.cap_mps.max(), abs=0.05)
    assert batch.peak_jerk_mps3[0] <= JERK_RANGE_MPS3[0] * 1.01


def test_profiles_of_a_power_limited_train_satisfy_the_relaxation(beijing):
    """The bound's rows (the power rows included) hold for every profile planned on the grid:
    the exact one and a heuristic's, each at its own running time when late."""
    from metro_ato.planning.bound import _Relaxation
    problem = _problem(beijing, 4, 1.15)
    for method in ("optimal", "rr-abc"):
        options = {"certify": False} if method == "optimal" else {"budget": 1500}
        r = plan(problem, method, rng=np.random.default_rng(3), **options)
        at = replace(problem, trip_time_s=max(problem.trip_time_s, r.running_time_s))
        assert _Relaxation(at).violation(0.5 * r.profile.v_mps ** 2) <= 1e-9, method
