"""Contracts over all four controllers: bounds, determinism, rejected parameters, NaN input."""
from __future__ import annotations

import math

import numpy as np
import pytest

from metro_ato.control import (
    CONTROLLERS,
    STATUS_INVALID_INPUT,
    DisturbanceObserverParams,
    PIDParams,
    ReferenceTable,
    TerminalSlidingModeParams,
    make_controller,
    run_closed_loop,
)
from metro_ato.control.base import command_limits
from metro_ato.errors import ParameterError
from metro_ato.plant import PlantParams, TrainPlant

NAMES = list(CONTROLLERS)


@pytest.fixture(scope="module")
def noisy_runs(scenario, reference_153):
    vehicle, line, limits = scenario
    params = PlantParams(delay_s=0.8, lag_s=0.2, speed_noise_std_mps=0.02,
                         mass_error_pct=5.0)
    out = {}
    for name in NAMES:
        runs = []
        for _ in range(2):
            plant = TrainPlant(vehicle, line, params, np.random.default_rng(7))
            ctrl = make_controller(name, 0.8, 0.2, envelope=plant.nominal_tables)
            runs.append((run_closed_loop(reference_153, ctrl, plant, limit=limits.safety),
                         plant, ctrl))
        out[name] = runs
    return out


@pytest.mark.parametrize("name", NAMES)
def test_commands_stay_inside_bounds_and_envelope(noisy_runs, name):
    result, plant, ctrl = noisy_runs[name][0]
    p = ctrl.params
    assert np.all(result.a_cmd_mps2 <= p.max_command_mps2 + 1e-12)
    assert np.all(result.a_cmd_mps2 >= p.min_command_mps2 - 1e-12)
    # the drive never delivers more than the envelope, whatever was asked
    m = plant.nominal_tables.effective_mass_kg
    hi = np.array([command_limits(plant.nominal_tables, s, v, 9.0, -9.0)[0]
                   for s, v in zip(result.s_m, result.v_mps)])
    assert np.all(result.traction_n <= hi * m + 1e-6)
    assert result.stopped and np.all(np.diff(result.s_m) >= 0.0)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_result(noisy_runs, name):
    (a, _, _), (b, _, _) = noisy_runs[name]
    assert np.array_equal(a.a_cmd_mps2, b.a_cmd_mps2)
    assert a.summary() == b.summary()


@pytest.mark.parametrize("name", NAMES)
def test_nan_measurement_or_reference_brakes_and_reports(scenario, name):
    vehicle, line, _ = scenario
    ctrl = make_controller(name, 0.5, 0.1)
    ref = ReferenceTable([0.0, 1.0, 2.0, 3.0], [1.0, 1.0, 1.0, 1.0], [0.0] * 4, 1.0)
    ctrl.reset()
    ok = ctrl.step(0.5, 0.5, 1.0, ref)
    assert ok.status != STATUS_INVALID_INPUT
    for s, v in [(math.nan, 1.0), (0.5, math.inf), (0.5, -math.inf)]:
        cmd = ctrl.step(0.6, s, v, ref)
        assert cmd.status == STATUS_INVALID_INPUT
        assert cmd.a_cmd_mps2 == ctrl.params.min_command_mps2 < 0
    bad_ref = ReferenceTable([0.0, math.nan, math.nan, math.nan], [1.0, math.nan, 1.0, 1.0],
                             [0.0, math.inf, 0.0, 0.0], 1.0)
    cmd = ctrl.step(1.2, 1.0, 1.0, bad_ref)
    assert cmd.status == STATUS_INVALID_INPUT and cmd.a_cmd_mps2 < 0


@pytest.mark.parametrize("kwargs, text", [
    ({"lag_s": 0.0}, "lag_s = 0.0 is not allowed: expected a lag time constant tau > 0"),
    ({"lag_s": -0.2}, "lag_s = -0.2"),
    ({"delay_s": -0.1}, "delay_s = -0.1 is not allowed: expected a transport delay T_d >= 0"),
    ({"p": 3, "q": 1}, "p/q = '3/1' is not allowed: expected a ratio strictly between 1 and 2"),
    ({"p": 5, "q": 5}, "p/q = '5/5'"),
    ({"p": 4, "q": 3}, "p = 4 is not allowed: expected a positive odd integer"),
    ({"beta_per_s": -1.0}, "beta_per_s = -1.0"),
    ({"switching_gain_mps2": -0.1}, "switching_gain_mps2 = -0.1 is not allowed: expected a "
                                    "finite number >= 0"),
    ({"boundary_layer": 0.0}, "boundary_layer = 0.0"),
    ({"adaptation_rates": (-0.1, 0.0, 0.0)}, r"adaptation_rates\[0\] = -0.1"),
    ({"shape_lag": "no"}, "shape_lag = 'no' is not allowed: expected True or False"),
    ({"follow_line": 1}, "follow_line = 1"), ({"adaptive": None}, "adaptive = None"),
    ({"predict": 0.0}, "predict = 0.0"), ({"exact_delay": "False"}, "exact_delay = 'False'"),
])
def test_bad_smc_parameters_are_rejected(kwargs, text):
    with pytest.raises(ParameterError, match=text):
        TerminalSlidingModeParams(**kwargs)


@pytest.mark.parametrize("kwargs, text", [
    ({"kp_per_s": -1.0}, "kp_per_s = -1.0"), ({"ki_per_s2": math.nan}, "ki_per_s2"),
    ({"min_command_mps2": 0.5}, "min_command_mps2 = 0.5"),
    ({"exact_delay": "yes"}, "exact_delay = 'yes' is not allowed: expected True or False"),
])
def test_bad_pid_parameters_are_rejected(kwargs, text):
    with pytest.raises(ParameterError, match=text):
        PIDParams(**kwargs)


def test_bad_observer_parameters_are_rejected():
    with pytest.raises(ParameterError, match="lag_s = 0.0"):
        DisturbanceObserverParams(lag_s=0.0)
    with pytest.raises(ParameterError, match="filter_s = -1.0"):
        DisturbanceObserverParams(filter_s=-1.0)


def test_registry_names_and_overrides():
    with pytest.raises(ParameterError, match="did you mean 'atsmc'"):
        make_controller("atsmcc", 0.5, 0.1)
    with pytest.raises(ParameterError, match="a field of TerminalSlidingModeParams"):
        make_controller("stsmc", 0.5, 0.1, gain=1.0)
    with pytest.raises(ParameterError, match="lag_s = 0.0"):
        make_controller("atsmc-dob", 0.5, 0.0)
    ctrl = make_controller("atsmc-dob", 0.8, 0.2, beta_per_s=0.7, dob_filter_s=0.9)
    assert ctrl.params.beta_per_s == 0.7 and ctrl.observer.params.filter_s == 0.9
    assert ctrl.observer.params.delay_s == 0.8
    assert {make_controller(n, 0.5, 0.1).name for n in NAMES} == set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_reset_restores_the_initial_behaviour(scenario, reference_153, name):
    vehicle, line, _ = scenario
    ctrl = make_controller(name, 0.5, 0.1)
    ref = ReferenceTable.from_profile(reference_153, 0.01)
    first = [ctrl.step(k * 0.01, 0.0, 0.0, ref).a_cmd_mps2 for k in range(200)]
    ctrl.reset()
    again = [ctrl.step(k * 0.01, 0.0, 0.0, ref).a_cmd_mps2 for k in range(200)]
    assert first == again


@pytest.mark.parametrize("name", NAMES)
def test_a_large_position_deficit_is_caught_up_at_a_bounded_rate(reference_153, name):
    """10 m or 2 m behind gives the same command: the catch-up does not grow without bound
    (a reference at the envelope must not push the train over the safety limit later).
    At 85 s the reference cruises (the same speed 2 m and 10 m back)."""
    ref = ReferenceTable.from_profile(reference_153, 0.01)
    commands = []
    for behind in (2.0, 10.0):
        ctrl = make_controller(name, 0.8, 0.2)
        s_ref, v_ref, _ = ref.at(85.0)
        commands.append(ctrl.step(85.0, s_ref - behind, v_ref, ref).a_cmd_mps2)
    assert commands[0] == pytest.approx(commands[1], abs=1e-12)
    ahead = make_controller(name, 0.8, 0.2)
    s_ref, v_ref, _ = ref.at(85.0)
    # ahead is never clipped: further ahead brakes harder
    assert ahead.step(85.0, s_ref + 10.0, v_ref, ref).a_cmd_mps2 < commands[0]


@pytest.mark.parametrize("name", NAMES)
def test_a_late_train_follows_the_braking_curve_in_position(reference_153, name):
    """In the final brake (135 s) a train 20 m behind, at the reference's speed *there*
    (1 m/s above v_r(t)), is commanded like a train on time: it is on the braking curve and
    is not asked to slow down to v_r(t) before reaching the stop."""
    ref = ReferenceTable.from_profile(reference_153, 0.01)
    s_ref, v_ref, _ = ref.at(135.0)
    s_late = s_ref - 20.0
    v_there = ref.speed_at_position(s_late)
    assert v_there > v_ref + 1.0
    late = make_controller(name, 0.8, 0.2).step(135.0, s_late, v_there, ref).a_cmd_mps2
    on_time = make_controller(name, 0.8, 0.2).step(135.0, s_ref, v_ref, ref).a_cmd_mps2
    assert late >= on_time - 0.05


def test_a_train_behind_a_coasting_reference_closes_the_gap(scenario, reference_153):
    """A 5 % lighter train comes out of the traction phase behind the reference; where the
    reference coasts (96-121 s) its speed also falls with position, but the train tracks
    time there: the deficit shrinks over the coast instead of growing to the stop (following
    the coast in position made ATSMC+DOB up to 1 s late after a long coast)."""
    vehicle, line, limits = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=1.2, lag_s=0.4, mass_error_pct=-5.0),
                       limits=limits)
    ctrl = make_controller("atsmc-dob", 1.2, 0.4, envelope=plant.nominal_tables)
    run = run_closed_loop(reference_153, ctrl, plant, limit=limits.safety)
    ref = ReferenceTable.from_profile(reference_153, 0.01)
    assert ref.coasting(105.0) and ref.coasting(120.0)
    deficit = [run.s_ref_m[k] - run.s_m[k] for k in np.searchsorted(run.t_s, [105.0, 120.0])]
    assert deficit[0] > 0.3 and deficit[1] < deficit[0]
