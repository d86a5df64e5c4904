"""Passing points with a time window: linearised inside the section when the planner refuses
the speed there as an end speed, split into two legs (the window exact) when it accepts it."""
import pytest

from metro_ato.journey.model import TimingPoint, journey_from_points
from metro_ato.journey.planner import CurveSettings, passing_report, plan_journey
from metro_ato.journey.verify import verify_plan
from metro_ato.sim.modes import Mode
from tests.journey.conftest import RESIM_ENERGY_TOLERANCE, RESIM_TIME_TOLERANCE


def journey_with(track, point):
    start, end = 2631.0, 3906.0      # stops 1 and 2 of the track (1275 m)
    points = [TimingPoint(start, 0.0, 0.0, 0.0, 0.0), point,
              TimingPoint(end, None, 130.0, 0.0, 0.0)]
    return journey_from_points("passing", track, points)


FAST = CurveSettings(certify=False)   # certification is not under test here


def test_a_window_inside_a_section_is_met_through_the_linearised_passing_time(track, template):
    free = plan_journey(journey_with(track, TimingPoint(3200.0)), template, settings=FAST)
    (report,) = passing_report(free)
    window = TimingPoint(3200.0, None, report["time_s"] - 4.0, 5.0, None)   # pass earlier
    plan = plan_journey(journey_with(track, window), template, settings=FAST)
    (report,) = passing_report(plan)
    assert report["meets"], report
    assert plan.split == () and "not split" in plan.notes[0] and "[0, 2] m/s" in plan.notes[0]


def test_a_point_passed_slowly_splits_the_section_and_its_window_is_exact(track, template):
    crawl = TimingPoint(3200.0, 70.0, 100.0, None, 1.5)
    plan = plan_journey(journey_with(track, crawl), template, settings=FAST)
    if not plan.split:
        pytest.fail(f"not split: {plan.notes}")
    assert [leg.leg.end_speed_mps for leg in plan.legs] == [1.5, 0.0]
    assert plan.legs[1].leg.start_speed_mps == 1.5
    (report,) = passing_report(plan)
    assert report["speed_mps"] == pytest.approx(1.5, abs=1e-6)
    assert 70.0 - 1e-3 <= report["time_s"] <= 100.0 + 1e-3     # exact to the planner's polish
    assert plan.legs[1].departure_s == pytest.approx(plan.legs[0].arrival_s, abs=1e-9)
    arrays = plan.arrays()
    assert not (arrays["mode"] == Mode.HOLD).any()
    for check in verify_plan(plan):
        assert abs(check.time_error) <= RESIM_TIME_TOLERANCE
        assert abs(check.energy_error) <= RESIM_ENERGY_TOLERANCE
        assert not check.above_limit, check
