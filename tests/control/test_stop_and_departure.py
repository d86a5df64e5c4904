"""The ATO functions around the controllers: exact reference resampling, the departure
against the holding brake, the precision stop; and the default scenario's targets on the
planner's profile."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.control import make_controller, run_closed_loop
from metro_ato.control.base import ReferenceTable, resample_profile
from metro_ato.plant.trip import departure_lead_s
from metro_ato.control.stopping import PrecisionStop, PrecisionStopParams
from metro_ato.errors import ParameterError
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.profile import SpeedProfile


def test_resampling_is_exact_on_constant_acceleration_cells():
    """Two 10 m cells: brake from 4 m/s at 0.4 m/s^2 and stop; s(t) is a parabola."""
    v = np.array([4.0, np.sqrt(16.0 - 2 * 0.4 * 10.0), 0.0])
    t = np.array([0.0, (4.0 - v[1]) / 0.4, 10.0])
    s = np.array([0.0, 10.0, 20.0])
    profile = SpeedProfile(t, s, v, np.array([-0.4, -0.4, 0.0]), np.zeros(3, dtype=np.int8), {})
    grid = np.linspace(0.0, 10.0, 101)
    s_got, v_got, _ = resample_profile(profile, grid)
    assert np.allclose(v_got, 4.0 - 0.4 * grid, atol=1e-12)
    assert np.allclose(s_got, 4.0 * grid - 0.2 * grid ** 2, atol=1e-9)
    linear, _, _ = profile.at_time(grid)
    assert np.max(np.abs(linear - s_got)) > 0.5  # what linear interpolation got wrong
    table = ReferenceTable.from_profile(profile, 0.01)
    assert table.speed_at_position(10.0) == pytest.approx(v[1], abs=1e-3)
    assert table.speed_at_position(1e6) == 0.0


def test_the_holding_brake_holds_the_train_while_the_drive_builds_up(scenario):
    vehicle, line, _ = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.5, lag_s=0.3))
    plant.reset(s0_m=0.0, hold_s=2.0)
    held = [plant.step(0.5) for _ in range(200)]
    assert all(st.s_m == 0.0 and st.v_mps == 0.0 for st in held)
    assert held[-1].actuator_mps2 == pytest.approx(0.5 * (1 - np.exp(-1.5 / 0.3)), rel=1e-6)
    moving = plant.step(0.5)
    assert moving.v_mps > 0.0 and moving.a_mps2 == pytest.approx(
        0.5 * (1 - np.exp(-1.51 / 0.3)) - 0.025, abs=0.01)  # full effort at once
    with pytest.raises(ParameterError, match="hold_s"):
        plant.reset(hold_s=-1.0)
    assert departure_lead_s(PlantParams(delay_s=0.8, lag_s=0.2)) == pytest.approx(1.8)


def test_the_precision_stop_brakes_to_the_point_and_pulls_a_short_train_on():
    stop = PrecisionStop(PrecisionStopParams(), delay_s=0.8, lag_s=0.2)
    assert stop.command(2045.0, 2000.0, 9.0, 0.0, True, False, -1.2) is None  # 45 m away
    u = stop.command(2045.0, 2025.0, 4.0, -0.03, True, False, -1.2)
    assert stop.engaged and stop.deceleration_mps2 == pytest.approx(16.0 / 40.0)
    assert u == pytest.approx(-0.4 + 0.03)  # on its curve: the curve's deceleration
    too_fast = stop.command(2045.0, 2025.0, 4.5, -0.03, True, False, -1.2)
    assert too_fast < u  # faster than the curve: more braking
    standing_short = stop.command(2045.0, 2044.5, 0.0, -0.03, True, True, -1.2)
    assert standing_short > 0.0  # no stall short of the stop: a controlled creep
    assert stop.holds(2045.0, 2044.98, 0.0, 0.05) and not stop.holds(2045.0, 2044.5, 0.0, 0.05)
    late = PrecisionStop(PrecisionStopParams(), 0.8, 0.2)
    assert late.command(2045.0, 1900.0, 0.0, 0.0, False, True, -1.2) > 0.0  # ended, far away
    with pytest.raises(ParameterError, match="max_deceleration_mps2"):
        PrecisionStopParams(min_deceleration_mps2=0.5, max_deceleration_mps2=0.2)


@pytest.mark.parametrize("delay, lag", [(0.8, 0.2), (1.2, 0.4)])
def test_default_scenario_meets_the_targets_on_the_planner_profile(scenario, planned_147,
                                                                  delay, lag):
    """The node graph's scenario (RR-ABC 147 s, headroom 1/0.9/0.2, ATSMC+DOB)."""
    vehicle, line, limits = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay, lag_s=lag), limits=limits)
    ctrl = make_controller("atsmc-dob", delay, lag, envelope=plant.nominal_tables)
    r = run_closed_loop(planned_147, ctrl, plant, limit=limits.safety)
    s = r.summary()
    assert r.stopped and s["atp_interventions"] == 0
    assert s["avg_speed_error_mps"] <= 0.05
    assert abs(s["stop_error_m"]) <= 0.1
    assert abs(s["arrival_time_error_s"]) <= 0.5
    assert s["energy_excess_pct"] <= 1.0
    assert s["avg_jerk_mps3"] <= 0.04
    assert s["min_safety_margin_mps"] > 0.0


def test_the_precision_stop_keeps_to_a_reference_that_brakes_harder_at_its_end():
    stop = PrecisionStop(PrecisionStopParams(), delay_s=0.8, lag_s=0.2)
    # 20 m to go at 4 m/s: a constant deceleration takes 2 d / v = 10 s.
    assert not stop.brakes_harder_later(2045.0, 2025.0, 4.0, 10.0)   # the reference is one
    assert stop.brakes_harder_later(2045.0, 2025.0, 4.0, 9.0)        # it arrives sooner
    assert not stop.brakes_harder_later(2045.0, 2025.0, 4.0, 11.0)   # it arrives later
    assert stop.command(2045.0, 2025.0, 4.0, 0.0, True, False, -1.2, True) is None
    assert not stop.engaged                                          # still tracking time
    late = PrecisionStop(PrecisionStopParams(), 0.8, 0.2)
    assert late.command(2045.0, 2025.0, 4.0, 0.0, True, True, -1.2, True) is not None
    assert late.engaged                                              # ended: always stops
