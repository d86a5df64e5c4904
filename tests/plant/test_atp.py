"""The plant's ATP (metro_ato.plant.atp): the true speed never crosses the EBI curve.

Property-based (hypothesis, derandomised, no example database), on the Qingdao interval and
on a TTOBench section whose train has no friction brake and no length (Beijing Subway on the
-24 per mille descent of CN_Songjiazhuang_Yizhuang, stop 2 -> 3): random references (the
coast reference or the graph's plan scaled in speed, many of them far over the safety limit),
random delays and lags, model mismatch, measurement noise and gusts, every controller; and
the plant alone under random command sequences (an ATO gone wrong). Deterministic tests pin
the event record, the hold to standstill and that the check can fail (ATP off).
"""
from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from metro_ato.control import make_controller, run_closed_loop
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.profile import SpeedProfile

# ATP_EXAMPLES=300 for a deeper (slow) search; the suite's default stays light.
PROPERTY = settings(max_examples=int(os.environ.get("ATP_EXAMPLES", "24")), deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


def scaled(profile: SpeedProfile, factor: float) -> SpeedProfile:
    """The same path at `factor` times the speed: v * k, t / k, a * k^2."""
    return SpeedProfile(profile.t_s / factor, profile.s_m, profile.v_mps * factor,
                        profile.a_mps2 * factor * factor, profile.mode,
                        dict(profile.meta, scaled_by=factor))


def ebi_excess(limits, s_m, v_mps) -> float:
    """Largest v - EBI(s) over a run [m/s] (< 0: always under the EBI curve)."""
    return float(np.max(np.asarray(v_mps) - limits.ebi.at(np.asarray(s_m))))


@PROPERTY
@given(factor=st.floats(0.85, 1.35),
       delay=st.sampled_from([0.0, 0.5, 0.8, 1.0, 1.2, 1.5]),
       lag=st.floats(0.05, 0.5),
       mass=st.floats(-10.0, 10.0), resistance=st.floats(-20.0, 20.0),
       noise=st.sampled_from([0.0, 0.02, 0.05]), gust=st.sampled_from([0.0, 0.01]),
       name=st.sampled_from(["atsmc-dob", "atsmc", "stsmc", "pid"]),
       seed=st.integers(0, 2**16))
def test_no_closed_loop_run_crosses_the_ebi_curve(scenario, reference_153, factor, delay,
                                                   lag, mass, resistance, noise, gust, name,
                                                   seed):
    vehicle, line, limits = scenario
    params = PlantParams(delay_s=delay, lag_s=lag, mass_error_pct=mass,
                         resistance_error_pct=resistance, speed_noise_std_mps=noise,
                         disturbance_std_mps2=gust)
    plant = TrainPlant(vehicle, line, params, np.random.default_rng(seed), limits=limits)
    ctrl = make_controller(name, delay, max(lag, 0.05), envelope=plant.nominal_tables)
    # unguarded (control/overspeed.py): the ATP itself is under test, on runs that overspeed
    result = run_closed_loop(scaled(reference_153, factor), ctrl, plant, max_overrun_s=20.0,
                             guard=False)
    event(f"ATP interventions: {min(len(plant.atp_events), 2)}")
    assert ebi_excess(limits, result.s_m, result.v_mps) <= 0.0, plant.atp_events


@PROPERTY
@given(s0=st.one_of(st.floats(0.0, 950.0), st.floats(1700.0, 2000.0)),
       v0_share=st.floats(0.3, 1.0),
       delay=st.floats(0.0, 1.5), lag=st.floats(0.0, 0.5), mass=st.floats(-20.0, 20.0),
       levels=st.lists(st.floats(-0.6, 3.0), min_size=1, max_size=4),
       hold_steps=st.integers(500, 4000))
def test_the_plant_alone_never_crosses_the_ebi_curve(scenario, s0, v0_share, delay, lag,
                                                     mass, levels, hold_steps):
    """Random piecewise-constant commands, mostly far above the traction envelope, from
    where the train can overspeed (the 17.7 per mille climb caps it under the EBI curve)."""
    vehicle, line, limits = scenario
    _never_above_the_ebi(vehicle, line, limits, s0, v0_share, PlantParams(
        delay_s=delay, lag_s=lag, mass_error_pct=mass), levels, hold_steps)


def test_an_overspeed_is_braked_to_standstill_and_recorded(scenario):
    vehicle, line, limits = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.5, lag_s=0.2), limits=limits)
    plant.reset(s0_m=300.0, v0_mps=18.0)
    states = [plant.step(3.0) for _ in range(6000)]  # full traction, whatever happens
    assert len(plant.atp_events) >= 1
    event = plant.atp_events[0]
    first = states[event.step - 1]
    assert (first.s_m, first.v_mps) == (event.s_m, event.v_mps)
    assert event.v_mps < event.ebi_mps and event.peak_bound_mps >= event.supervised_mps - 0.02
    assert event.t_s == pytest.approx(event.step * 0.01)
    # From the trigger to standstill the brake holds: the speed falls to zero (after the
    # traction decays and the brake builds up), and the train is released only then.
    after = [st.v_mps for st in states[event.step:]]
    stop = next(i for i, v in enumerate(after) if v == 0.0)
    build_up = int(vehicle.emergency_brake.brake_build_up_s / 0.01) + 40
    assert all(b <= a + 1e-12 for a, b in zip(after[build_up:stop], after[build_up + 1:stop]))
    assert max(after[:stop]) <= event.peak_bound_mps + 1e-9  # the bound the trigger used
    braked = states[event.step + build_up:event.step + stop]
    # the emergency brake: the train's own emergency deceleration (here its braking envelope)
    a_e = vehicle.emergency_deceleration_mps2([st.v_mps for st in braked])
    assert np.all(np.array([st.braking_n for st in braked])
                  >= 0.999 * vehicle.effective_mass_kg * a_e)
    assert np.all(a_e <= vehicle.braking.force_n([st.v_mps for st in braked])
                  / vehicle.effective_mass_kg + 1e-12)
    assert not plant.emergency_braking or states[-1].v_mps == 0.0
    assert ebi_excess(limits, [st.s_m for st in states], [st.v_mps for st in states]) <= 0.0


def test_without_the_atp_the_same_drive_crosses_the_ebi_curve(scenario):
    """The property can fail: switch the ATP off and full traction goes over the curve."""
    vehicle, line, limits = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.5, lag_s=0.2, atp=False))
    plant.reset(s0_m=300.0, v0_mps=18.0)
    states = [plant.step(3.0) for _ in range(6000)]
    assert plant.atp_tables is None and plant.atp_events == []
    assert ebi_excess(limits, [st.s_m for st in states], [st.v_mps for st in states]) > 0.5


def test_a_nominal_trip_has_no_intervention(scenario, reference_153):
    vehicle, line, limits = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.8, lag_s=0.2), limits=limits)
    ctrl = make_controller("atsmc-dob", 0.8, 0.2, envelope=plant.nominal_tables)
    result = run_closed_loop(reference_153, ctrl, plant)
    assert plant.atp_events == [] and result.summary()["atp_interventions"] == 0


@pytest.fixture(scope="module")
def beijing():
    """Beijing Subway on CN_Songjiazhuang_Yizhuang stop 2 -> 3 and the graph's plan for it."""
    from metro_ato.io import load_interval, load_train
    from metro_ato.planning.api import plan
    from metro_ato.planning.problem import PlanningProblem
    from metro_ato.safety import compute_safety_limits

    vehicle = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 2, 3)
    problem = PlanningProblem(vehicle, line, 150.0, traction_share=1.0, braking_share=0.9,
                              speed_margin_mps=0.2)
    profile = plan(problem, method="rr-abc", rng=np.random.default_rng(1)).profile
    return vehicle, line, compute_safety_limits(vehicle, line), profile


@PROPERTY
@given(factor=st.floats(0.9, 1.3),
       delay=st.sampled_from([0.0, 0.5, 1.2, 1.5]), lag=st.floats(0.05, 0.5),
       mass=st.floats(-10.0, 10.0), resistance=st.floats(-20.0, 20.0),
       name=st.sampled_from(["atsmc-dob", "atsmc", "stsmc", "pid"]))
def test_no_run_of_a_train_without_friction_brake_crosses_the_ebi_curve(
        beijing, factor, delay, lag, mass, resistance, name):
    vehicle, line, limits, profile = beijing
    params = PlantParams(delay_s=delay, lag_s=lag, mass_error_pct=mass,
                         resistance_error_pct=resistance)
    plant = TrainPlant(vehicle, line, params, limits=limits)
    ctrl = make_controller(name, delay, max(lag, 0.05), envelope=plant.nominal_tables)
    result = run_closed_loop(scaled(profile, factor), ctrl, plant, max_overrun_s=20.0,
                             guard=False)
    event(f"ATP interventions: {min(len(plant.atp_events), 2)}")
    assert ebi_excess(limits, result.s_m, result.v_mps) <= 0.0, plant.atp_events
    # the emergency brake is what the (nominal) train's brakes give, never more
    if plant.atp_events and mass == 0.0:
        braking = np.asarray(result.braking_n)
        v = np.asarray(result.v_mps)[:len(braking)]
        assert np.all(braking <= vehicle.braking.force_n(v) * 1.001 + 1.0)


@PROPERTY
@given(s0=st.floats(0.0, 2300.0), v0_share=st.floats(0.3, 1.0),
       delay=st.floats(0.0, 1.5), lag=st.floats(0.0, 0.5), mass=st.floats(-20.0, 20.0),
       levels=st.lists(st.floats(-0.6, 3.0), min_size=1, max_size=4),
       hold_steps=st.integers(300, 3000))
def test_a_train_without_friction_brake_alone_never_crosses_the_ebi_curve(
        beijing, s0, v0_share, delay, lag, mass, levels, hold_steps):
    vehicle, line, limits, _ = beijing
    _never_above_the_ebi(vehicle, line, limits, s0, v0_share, PlantParams(
        delay_s=delay, lag_s=lag, mass_error_pct=mass), levels, hold_steps)


def test_the_graphs_plan_on_a_ttobench_section_has_no_intervention(beijing):
    """The brief's case: before the train's own braking figures and the ATP's room, the
    ATP braked this run in its final brake and the train arrived ~19 s late."""
    vehicle, line, limits, profile = beijing
    for delay, lag in ((0.5, 0.1), (1.2, 0.4)):
        plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay, lag_s=lag),
                           limits=limits)
        ctrl = make_controller("atsmc-dob", delay, lag, envelope=plant.nominal_tables)
        result = run_closed_loop(profile, ctrl, plant, limit=limits.safety)
        summary = result.summary()
        assert summary["atp_interventions"] == 0, plant.atp_events
        assert abs(summary["arrival_time_error_s"]) < 0.5 and result.stopped


def _never_above_the_ebi(vehicle, line, limits, s0, v0_share, params, levels, hold_steps):
    """Drive the plant alone from s0 at v0_share x 0.95 x the EBI speed there with each of
    `levels` held for `hold_steps` steps; it never crosses the EBI curve."""
    plant = TrainPlant(vehicle, line, params, limits=limits)
    v0 = v0_share * float(limits.ebi.at(s0)) * 0.95
    plant.reset(s0_m=s0, v0_mps=v0)
    s, v = [s0], [v0]
    for level in levels:
        for _ in range(hold_steps):
            state = plant.step(level)
            s.append(state.s_m)
            v.append(state.v_mps)
            if state.s_m >= line.length_m:
                break
    event(f"ATP interventions: {min(len(plant.atp_events), 2)}")
    assert ebi_excess(limits, s, v) <= 0.0, plant.atp_events
