"""Controllers work from the train and line data alone: what they take from the
nominal train, the coasting where the reference coasts, and a few short TTOBench sections
tracked to every target (the whole study: scripts/bench_lines_tracking.py)."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.control import ReferenceTable, make_controller, run_closed_loop
from metro_ato.control.registry import largest_resistance_mps2, train_settings
from metro_ato.io import load_interval, load_train
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.planning.api import plan
from metro_ato.planning.problem import PlanningProblem
from metro_ato.profile import SpeedProfile
from metro_ato.safety import compute_safety_limits
from metro_ato.sim.modes import Mode
from metro_ato.model.tables import TrainTables

HEADROOM = dict(traction_share=1.0, braking_share=0.9, speed_margin_mps=0.2)
NAMES = ("atsmc-dob", "atsmc", "stsmc", "pid")


@pytest.mark.parametrize("name", NAMES)
def test_each_train_fixes_the_command_range_the_stop_and_the_estimate_bounds(name):
    for train, line_name in (("qingdao", "qingdao"),
                             ("ttobench:CN_Beijing_Subway",
                              "ttobench:CN_Songjiazhuang_Yizhuang"),
                             ("ttobench:CH_Stadler_FLIRT_TPF",
                              "ttobench:CH_Stadelhofen_Altstetten")):
        vehicle = load_train(train)
        tables = TrainTables(vehicle, load_interval(line_name, 0, 1))
        m = vehicle.effective_mass_kg
        ctrl = make_controller(name, 0.8, 0.2, envelope=tables)
        p = ctrl.params
        v = np.linspace(0.0, vehicle.max_speed_mps, 200)
        assert p.max_command_mps2 == pytest.approx(vehicle.traction.force_n(v).max() / m)
        assert p.min_command_mps2 == pytest.approx(-vehicle.braking.force_n(v).max() / m)
        low = vehicle.braking.force_n(np.linspace(0.0, 9.99, 50)).min() / m
        if vehicle.max_deceleration_mps2 is not None:
            low = min(low, vehicle.max_deceleration_mps2)
        assert p.stop.max_deceleration_mps2 == pytest.approx(low, rel=1e-3)
        assert p.min_command_mps2 <= p.hold_brake_mps2 < 0.0
        bound = 1.5 * largest_resistance_mps2(tables)
        if name == "pid":
            assert p.integral_limit_mps2 == pytest.approx(bound)
        else:
            assert p.a_hat_bounds_mps2 == pytest.approx((-bound, bound))
    assert train_settings(name, tables)["stop"].max_deceleration_mps2 == pytest.approx(1.1)


def test_the_qingdao_train_stops_on_its_own_braking():
    """The precision stop never plans more than the 166 kN of Eq. 4 can give."""
    vehicle = load_train()
    tables = TrainTables(vehicle, load_interval())
    ctrl = make_controller("atsmc-dob", 0.8, 0.2, envelope=tables)
    assert ctrl.params.stop.max_deceleration_mps2 == pytest.approx(
        166e3 / vehicle.effective_mass_kg)


def _coasting_profile() -> SpeedProfile:
    """Traction to 10 m/s, 10 s of coasting (at constant speed: no resistance), a brake."""
    t = np.array([0.0, 10.0, 20.0, 30.0])
    v = np.array([0.0, 10.0, 10.0, 0.0])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    a = np.append(np.diff(v) / np.diff(t), 0.0)
    mode = np.array([Mode.TRACTION, Mode.COAST, Mode.BRAKE, Mode.BRAKE], dtype=np.int8)
    return SpeedProfile.from_arrays({"t_s": t, "s_m": s, "v_mps": v, "a_mps2": a,
                                     "mode": mode})


def test_the_reference_knows_where_it_coasts():
    ref = ReferenceTable.from_profile(_coasting_profile(), 0.01)
    assert not ref.coasting(5.0) and ref.coasting(10.0) and ref.coasting(19.99)
    assert not ref.coasting(20.0) and not ref.coasting(40.0) and not ref.coasting(-1.0)


@pytest.mark.parametrize("name", NAMES)
def test_where_the_reference_coasts_small_errors_are_left_alone(name):
    """A train 0.02 m/s over its coasting reference: inside the dead zone the command is
    zero force (less what the observer finds the model misses); with the coasting logic off
    (dead zone < 0) the feedback brakes it."""
    ref = ReferenceTable.from_profile(_coasting_profile(), 0.01)
    for dz in (1.0, -1.0):
        ctrl = make_controller(name, 0.5, 0.1, coast_dead_zone_mps2=dz)
        commands, missed = [], []
        for k in range(1800):
            t = k * 0.01
            s, v, _ = ref.at(t)
            if 10.0 <= t < 20.0:
                v += 0.02
            commands.append(ctrl.step(t, s, v, ref).a_cmd_mps2)
            obs = getattr(ctrl, "observer", None)
            missed.append(obs.estimate_mps2 if obs is not None else 0.0)
        window = slice(1100, 1350)  # the coast phase where the commands act
        coast, rest = np.array(commands[window]), -np.array(missed[window])
        if dz > 0:
            assert np.allclose(coast, rest, rtol=0.0, atol=1e-12)
        else:
            assert np.mean(coast - rest) < -1e-3


# Short sections the whole study (BENCHMARKS.md, "Tracking on every line") shows meeting
# every target with ATSMC+DOB at both delay pairs; neither is a training section.
PINNED = (("ttobench:CN_Songjiazhuang_Yizhuang", "ttobench:CN_Beijing_Subway", 3, 1.3),
          ("ttobench:CH_Stadelhofen_Altstetten", "ttobench:CH_Stadler_FLIRT_TPF", 2, 1.3))


@pytest.fixture(scope="module", params=PINNED, ids=lambda c: f"{c[0][9:]}-{c[2]}-x{c[3]:g}")
def pinned(request):
    line_name, train_name, section, factor = request.param
    vehicle = load_train(train_name)
    line = load_interval(line_name, section, section + 1)
    t_min = PlanningProblem(vehicle, line, 1e6, **HEADROOM).track.minimum_running_time_s
    problem = PlanningProblem(vehicle, line, round(factor * t_min, 2), **HEADROOM)
    profile = plan(problem, method="rr-abc", rng=np.random.default_rng(1)).profile
    return vehicle, line, compute_safety_limits(vehicle, line), profile


@pytest.mark.parametrize("delay, lag", [(0.5, 0.1), (1.2, 0.4)])
def test_atsmc_dob_meets_every_target_on_ttobench_sections(pinned, delay, lag):
    vehicle, line, limits, profile = pinned
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay, lag_s=lag), limits=limits)
    ctrl = make_controller("atsmc-dob", delay, lag, envelope=plant.nominal_tables)
    s = run_closed_loop(profile, ctrl, plant, limit=limits.safety).summary()
    assert s["stopped"] and s["atp_interventions"] == 0, plant.atp_events
    assert s["avg_speed_error_mps"] <= 0.05 and abs(s["stop_error_m"]) <= 0.1, s
    assert abs(s["arrival_time_error_s"]) <= 0.5 and s["energy_excess_pct"] <= 1.0, s
    assert s["avg_jerk_mps3"] <= 0.04 and s["min_safety_margin_mps"] >= 0.0, s


def test_the_known_resistance_is_read_as_the_references_cells_book_it():
    """Booked over a profile's cells, the controller's known resistance spreads the line's
    jumps over each cell (their mean, as the planners book a cell, model.dynamics) and keeps
    a vertical curve's linear change as it is."""
    from metro_ato.control.smc import LineResistance
    from metro_ato.model.dynamics import cell_mean_line_resistance_n
    vehicle = load_train("ttobench:CH_Stadler_FLIRT_TPF")
    stepped = load_interval("ttobench:CH_Stadelhofen_Altstetten", 0, 1)
    cells = np.linspace(0.0, stepped.length_m, 97)        # ~ 10 m cells, not on the steps
    booked = LineResistance(TrainTables(vehicle, stepped), cells.tolist())
    static, quad = cell_mean_line_resistance_n(vehicle, stepped, cells)
    m = vehicle.effective_mass_kg
    davis = -vehicle.davis.force_n(np.array([12.0]))[0] / m
    for k in (0, 10, 40, 95):
        for x in (cells[k] + 0.1, 0.5 * (cells[k] + cells[k + 1]), cells[k + 1] - 0.1):
            expected = davis - (static[k] + quad[k] * 144.0) / m
            assert booked.at(float(x), 12.0) == pytest.approx(expected, rel=1e-6)
    curved = stepped.with_vertical_curves(2000.0)
    tables = TrainTables(vehicle, curved)
    booked, point = LineResistance(tables, cells.tolist()), LineResistance(tables)
    for x in np.linspace(0.0, curved.length_m - 0.1, 501):
        assert booked.at(float(x), 12.0) == pytest.approx(point.at(float(x), 12.0), abs=1e-12)


def test_the_path_means_of_the_known_resistance_are_exact_and_continuous():
    """The predictor's disturbance over the path ahead: the plain and the path-left weighted
    mean of the known resistance, equal to a fine numerical integral (steps and a vertical
    curve), and moving continuously as a gradient step comes into the path (a three-point
    rule jumps there by a share of the step)."""
    from metro_ato.control.smc import LineResistance
    vehicle = load_train("ttobench:CN_Beijing_Subway")
    stepped = load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 2, 3)  # 894 m: -24 -> 0
    for line in (stepped, stepped.with_vertical_curves(3000.0)):
        known = LineResistance(TrainTables(vehicle, line))
        for s0, ahead, v in ((870.0, 22.6, 18.8), (20.0, 6.8, 5.6), (1.0, 0.4, 1.0),
                             (line.length_m - 5.0, 30.0, 3.0)):
            x = (np.arange(200_000) + 0.5) * (ahead / 200_000)
            f = np.array([known.at(s0 + xi, v) for xi in x])
            mean, weighted = known.path_means(s0, ahead, v)
            assert mean == pytest.approx(f.mean(), abs=1e-7)
            assert weighted == pytest.approx(np.mean(2.0 * (ahead - x) / ahead * f), abs=1e-7)
        assert known.path_means(100.0, 0.0, 10.0) == (known.at(100.0, 10.0),) * 2
        known.path_means(100.0, 1e300, 1e300)  # an absurd measurement: no OverflowError
    known = LineResistance(TrainTables(vehicle, stepped))
    step = abs(known.at(895.0, 18.8) - known.at(893.0, 18.8))
    assert step > 0.2  # the 24 per mille step, m/s^2
    means = np.array([known.path_means(s, 22.6, 18.8) for s in np.arange(860.0, 900.0, 0.01)])
    assert np.abs(np.diff(means, axis=0)).max() < 1e-3 * step


def test_a_reference_carries_its_profiles_cells():
    profile = _coasting_profile()
    ref = ReferenceTable.from_profile(profile, 0.01)
    assert ref.cells_s_m == pytest.approx(profile.s_m.tolist())
    assert ReferenceTable([0.0, 1.0], [1.0, 1.0], [0.0, 0.0], 1.0).cells_s_m == []


def test_a_plan_that_holds_its_force_across_gradient_steps_is_tracked_within_the_jerk():
    """Yizhuang 12 -> 13 at 1.15 x T_min, (1.2, 0.4): RR-ABC's comfort plan regulates its
    traction across the 2-4 per mille steps, and the train, whose force cannot step, had
    0.042 m/s^3 for the plan's 0.036. plan_for_tracking now budgets the train's variation
    (planning.comfort) and gives the comfort LP's plan, which ATSMC+DOB, feeding the plan's
    force forward as its cells book it, tracks within 0.04 m/s^3 and every other target."""
    from metro_ato.planning.comfort import COMFORT_METHOD, train_average_jerk_mps3
    from metro_ato.planning.headroom import plan_for_tracking
    vehicle = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 12, 13)
    t_min = PlanningProblem(vehicle, line, 1e6, **HEADROOM).track.minimum_running_time_s
    tracked = plan_for_tracking(PlanningProblem(vehicle, line, round(1.15 * t_min, 2),
                                                **HEADROOM), "rr-abc", 1)
    assert tracked.result.method == COMFORT_METHOD
    assert train_average_jerk_mps3(tracked.problem, tracked.result.profile) <= 0.036 + 1e-6
    limits = compute_safety_limits(vehicle, line)
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=1.2, lag_s=0.4), limits=limits)
    ctrl = make_controller("atsmc-dob", 1.2, 0.4, envelope=plant.nominal_tables)
    s = run_closed_loop(tracked.result.profile, ctrl, plant, limit=limits.safety).summary()
    assert s["stopped"] and s["atp_interventions"] == 0, plant.atp_events
    assert s["avg_jerk_mps3"] <= 0.04, s
    assert s["avg_speed_error_mps"] <= 0.05 and abs(s["stop_error_m"]) <= 0.1, s
    assert abs(s["arrival_time_error_s"]) <= 0.5 and s["energy_excess_pct"] <= 1.0, s
