"""The coast-mode reference builder and the reference look-up."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.control import CoastReferenceParams, ReferenceTable, coast_reference
from metro_ato.control.reference import profile_traction_n
from metro_ato.errors import InfeasibleError, ParameterError
from metro_ato.metrics import average_jerk_mps3, jerk_mps3
from metro_ato.model.dynamics import max_braking_force_n, max_traction_force_n, \
    total_resistance_n


def test_reference_is_feasible_and_on_time(scenario, reference_153):
    vehicle, line, limits = scenario
    p = reference_153
    assert p.running_time_s == pytest.approx(153.0, abs=0.05)
    assert p.s_m[-1] == pytest.approx(line.length_m, abs=0.01) and p.v_mps[-1] == 0.0
    assert np.all(p.v_mps <= limits.safety.at(p.s_m) + 1e-9)
    assert p.meta["method"] == "coast-reference" and p.meta["coast_start_m"] < line.length_m
    # consistent kinematics: s and v integrate a and v on the output step
    dt = np.diff(p.t_s)
    assert np.allclose(np.diff(p.v_mps), p.a_mps2[:-1] * dt, atol=1e-6)
    # the nominal train can do it: traction and braking inside the envelopes
    need = vehicle.effective_mass_kg * p.a_mps2 + total_resistance_n(vehicle, line, p.s_m,
                                                                     p.v_mps)
    assert np.all(need <= max_traction_force_n(vehicle, line, p.s_m, p.v_mps) + 1.0)
    assert np.all(-need <= max_braking_force_n(vehicle, line, p.s_m, p.v_mps) + 1.0)
    # the driving force is smoothed: its rate per unit mass is a comfortable jerk (gradient
    # changes still step the acceleration itself)
    assert np.max(np.abs(jerk_mps3(p.t_s, need / vehicle.effective_mass_kg))) < 1.0
    assert average_jerk_mps3(p.t_s, p.a_mps2) < 0.04
    assert np.all(profile_traction_n(p, vehicle, line) >= 0.0)


def test_longer_trip_times_coast_more_and_bad_times_are_rejected(scenario):
    vehicle, line, limits = scenario
    slow = coast_reference(vehicle, line, 170.0, limit=limits.safety)
    assert slow.running_time_s == pytest.approx(170.0, abs=0.05)
    assert slow.meta["coast_start_m"] < 1500.0
    with pytest.raises(InfeasibleError, match="too short"):
        coast_reference(vehicle, line, 140.0, limit=limits.safety)
    with pytest.raises(ParameterError, match="trip_time_s"):
        coast_reference(vehicle, line, -3.0, limit=limits.safety)
    with pytest.raises(ParameterError, match="traction_mu"):
        CoastReferenceParams(traction_mu=1.5)


def test_reference_table_reads_the_profile(reference_153):
    table = ReferenceTable.from_profile(reference_153, 0.01)
    for t in (0.0, 12.345, 80.0, 150.5):
        s, v, a = reference_153.at_time(t)
        got = table.at(t)
        assert got[0] == pytest.approx(float(s), abs=1e-6)
        assert got[1] == pytest.approx(float(v), abs=1e-6)
    assert table.at(1e4) == (table.stop_m, 0.0, 0.0)
    assert table.preview(10.0, 0.3)[2] == table.at(10.3)[2]


def test_the_acceleration_held_over_a_step_integrates_to_the_reference_speed(planned_147):
    """A step that holds one of the planner's cell boundaries holds the step's mean
    acceleration, not the earlier cell's: the held accelerations add up to the speed."""
    profile = planned_147
    table = ReferenceTable.from_profile(profile, 0.01)
    _, v, a, _ = table.samples()
    v, a = np.asarray(v), np.asarray(a)
    assert np.max(np.abs(np.diff(v) - a[:-1] * 0.01)) < 1e-12
    # ... where the cells' acceleration steps, the step's mean lies between the two cells'
    k = int(np.argmax(np.abs(np.diff(profile.a_mps2[:-1]))))
    step = int(profile.t_s[k + 1] / 0.01)
    lo, hi = sorted((profile.a_mps2[k], profile.a_mps2[k + 1]))
    assert lo - 1e-9 <= a[step] <= hi + 1e-9
