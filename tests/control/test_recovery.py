"""The recovery reference a controller tracks after it lost the train (watchdog or ATP brake,
a restart mid-trip): from a standing or slowed train mid-line to the stop, on target."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.control import make_controller, run_closed_loop
from metro_ato.control.recovery import recovery_profile
from metro_ato.errors import ParameterError
from metro_ato.plant import PlantParams, TrainPlant


@pytest.mark.parametrize("s0, v0", [(420.0, 0.0), (420.0, 12.0), (1500.0, 5.0),
                                    (2030.0, 0.0)])
def test_from_mid_line_to_the_stop_on_target(scenario, planned_147, s0, v0):
    vehicle, line, limits = scenario
    recovery = recovery_profile(planned_147, vehicle, line, s0, v0)
    # never above the plan at any position, starts from the train's state, ends at rest
    plan_v = np.sqrt(np.interp(recovery.s_m, planned_147.s_m, planned_147.v_mps ** 2))
    assert np.all(recovery.v_mps <= plan_v + 1e-9)
    assert recovery.s_m[0] == s0 and recovery.v_mps[0] <= v0 and recovery.v_mps[-1] == 0.0
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.8, lag_s=0.2), limits=limits)
    ctrl = make_controller("atsmc-dob", 0.8, 0.2, envelope=plant.nominal_tables)
    result = run_closed_loop(recovery, ctrl, plant, limit=limits.safety, lead_s=0.0)
    s = result.summary()
    assert result.stopped and s["atp_interventions"] == 0
    assert abs(s["stop_error_m"]) <= 0.1
    assert s["min_safety_margin_mps"] > 0.0


def test_bad_state_is_rejected(scenario, planned_147):
    vehicle, line, _ = scenario
    with pytest.raises(ParameterError, match="v0_mps"):
        recovery_profile(planned_147, vehicle, line, 100.0, -1.0)
