"""Re-planning from a train state: a late departure, a delay beyond the slack (least lateness),
a state mid-section; pure (the plan is not changed)."""
import numpy as np
import pytest

from metro_ato.errors import ParameterError
from metro_ato.journey.replan import TrainState, reallocate, replan


def end_time(plan):
    return plan.journey.stops[-1].arrival.latest_s


def test_a_late_departure_is_caught_up_at_an_energy_cost(small_plan):
    stop = small_plan.journey.stops[1]
    planned = small_plan.legs[1]
    delay = 0.5 * (planned.allocated_time_s - planned.min_time_s)   # half the slack left
    late = TrainState(planned.departure_s + delay, stop.position_m, 0.0)
    r = replan(small_plan, late)
    assert r.at_stop and r.leg == 1 and not r.misses
    assert r.allocation.arrival_s[-1] == pytest.approx(end_time(small_plan), abs=1e-4)
    # it leaves at once, or waits the little the plan runs short of its time (the terminus
    # window is one instant)
    assert late.time_s <= r.profile.t_s[0] <= late.time_s + 2.0
    assert r.profile.t_s[-1] <= planned.arrival_s + 1e-6
    assert r.energy_j > planned.energy_j


def test_a_delay_beyond_the_slack_is_the_least_lateness(small_plan):
    stop = small_plan.journey.stops[1]
    state = TrainState(small_plan.legs[1].departure_s + 100.0, stop.position_m, 0.0)
    alloc, leg, at_stop = reallocate(small_plan, state)
    (miss,) = alloc.misses
    expected = state.time_s + small_plan.curves[1].min_time_s - end_time(small_plan)
    assert miss.kind == "late" and miss.by_s == pytest.approx(expected, abs=1e-3)
    assert "arrival at stop 3: late by" in miss.describe()


def mid_state(plan, leg=0, fraction=0.5, dv=0.0, dt=0.0):
    lp = plan.legs[leg]
    k = int(fraction * (len(lp.profile.s_m) - 1))
    return TrainState(lp.departure_s + lp.profile.t_s[k] + dt, lp.start_m + lp.profile.s_m[k],
                      float(lp.profile.v_mps[k]) + dv)


def test_mid_section_replan_reaches_the_next_stop_and_keeps_the_timetable(small_plan):
    state = mid_state(small_plan, dv=-2.0, dt=3.0)   # braked off the plan, 3 s late
    r = replan(small_plan, state)
    assert not r.at_stop and r.leg == 0 and not r.misses
    next_stop = small_plan.journey.stops[1].position_m
    assert abs(r.profile.s_m[0] - state.position_m) <= small_plan.template.step_m
    assert r.profile.s_m[-1] == pytest.approx(next_stop)
    assert r.profile.v_mps[-1] == 0.0 and r.profile.t_s[0] == pytest.approx(state.time_s)
    assert r.allocation.arrival_s[-1] == pytest.approx(end_time(small_plan), abs=1e-4)
    assert r.profile.v_mps[0] == pytest.approx(state.speed_mps)


def test_mid_section_replan_starts_at_the_state_speed_exactly(small_plan):
    state = mid_state(small_plan, dv=-2.0)
    r = replan(small_plan, state)
    assert r.profile.v_mps[0] == pytest.approx(state.speed_mps)
    assert r.profile.s_m[0] == pytest.approx(state.position_m)


def test_replan_is_pure(small_plan):
    before = small_plan.allocation.running_time_s.copy()
    state = TrainState(small_plan.legs[1].departure_s + 5.0,
                       small_plan.journey.stops[1].position_m)
    a, b = replan(small_plan, state), replan(small_plan, state)
    np.testing.assert_array_equal(a.allocation.running_time_s, b.allocation.running_time_s)
    np.testing.assert_array_equal(a.profile.v_mps, b.profile.v_mps)
    np.testing.assert_array_equal(small_plan.allocation.running_time_s, before)


@pytest.mark.parametrize("state, match", [
    (dict(time_s=0.0, position_m=1e6), "position_m = 1000000.0 is not allowed"),
    (dict(time_s=float("nan"), position_m=3000.0), "time_s = nan"),
    (dict(time_s=0.0, position_m=3000.0, speed_mps=-1.0), "speed_mps = -1.0"),
])
def test_bad_states_are_rejected(small_plan, state, match):
    with pytest.raises(ParameterError, match=match):
        replan(small_plan, TrainState(**state))
