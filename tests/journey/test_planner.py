"""Planning a journey with the exact method: windows met, plans within the target gap of their
certified bounds, re-simulated by metro_ato.sim to their stated time and energy, never above
the safety limit; unreachable windows are named with the amount they miss by."""
from dataclasses import replace
import re

import numpy as np
import pytest

from metro_ato.errors import InfeasibleError
from metro_ato.journey.model import TimingPoint
from metro_ato.journey.planner import plan_journey
from metro_ato.journey.verify import verify_plan
from metro_ato.sim.modes import Mode
from tests.journey.conftest import (ENVELOPE_TOLERANCE, RESIM_ENERGY_TOLERANCE,
                                    RESIM_TIME_TOLERANCE)


def test_optimal_plan_meets_the_timetable_near_its_bound(small_plan, small_journey):
    end = small_journey.stops[-1].arrival.latest_s
    arrival = small_plan.legs[-1].arrival_s
    assert end - 2.0 <= arrival <= end + 1e-6    # a plan may run up to the solver's step short
    assert small_plan.allocation.arrival_s[-1] == pytest.approx(end, abs=1e-4)
    assert small_plan.legs[1].departure_s >= small_plan.legs[0].arrival_s + 30.0 - 1e-6
    for leg in small_plan.legs:
        assert leg.min_time_s < leg.allocated_time_s
        assert leg.lower_bound_j <= leg.energy_j
    assert small_plan.energy_j <= 1.005 * small_plan.lower_bound_j


def test_every_plan_resimulates_to_its_time_and_energy_under_the_safety_limit(small_plan):
    for check in verify_plan(small_plan):
        assert abs(check.time_error) <= RESIM_TIME_TOLERANCE
        assert abs(check.energy_error) <= RESIM_ENERGY_TOLERANCE
        assert check.worst_control_factor <= 1.0 + ENVELOPE_TOLERANCE
        assert not check.above_limit, check


def test_the_journey_profile_is_one_run_with_dwells(small_plan):
    arrays = small_plan.arrays()
    assert np.all(np.diff(arrays["t_s"]) > 0) and np.all(np.diff(arrays["s_m"]) >= -1e-9)
    hold = arrays["mode"] == Mode.HOLD
    assert hold.sum() == 1 and arrays["v_mps"][hold][0] == 0.0
    assert arrays["s_m"][-1] == pytest.approx(small_plan.journey.stops[-1].position_m)


def test_baselines_on_the_same_curves(small_plan, small_journey, template):
    prop = plan_journey(small_journey, template, "proportional",
                        replace(small_plan.settings, certify=False), curves=small_plan.curves)
    t_min = np.array([leg.min_time_s for leg in prop.legs])
    np.testing.assert_allclose(prop.allocation.running_time_s / t_min,
                               prop.allocation.running_time_s[0] / t_min[0])
    # the optimal allocation's predicted energy is the least on these curves
    assert small_plan.allocation.total_predicted_energy_j <= \
        prop.allocation.total_predicted_energy_j + 1e-6


def test_unreachable_window_names_the_stop_and_the_amount(small_journey, template):
    stop = small_journey.stops[1]
    late = replace(stop, arrival=TimingPoint(stop.position_m, None, 60.0, 0.0, 0.0))
    journey = replace(small_journey, stops=(small_journey.stops[0], late,
                                            small_journey.stops[2]))
    with pytest.raises(InfeasibleError, match=r"arrival at stop 2 \(3906 m\) has latest time "
                       r"60 s, \d+\.\d\d s earlier than the fastest run reaches it") as err:
        plan_journey(journey, template)
    short, fastest = re.search(r"(\d+\.\d\d) s earlier .* \((\d+\.\d\d) s\)",
                               str(err.value)).groups()
    assert float(short) == pytest.approx(float(fastest) - 60.0, abs=0.011)
    assert float(fastest) > 60.0
