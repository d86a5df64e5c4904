"""A line service in the core: stations by timetable, a late departure made up by a re-plan,
the return trip, an off-plan train re-planned mid-section, bad input."""
import numpy as np
import pytest

from metro_ato.errors import ParameterError
from metro_ato.plant.train_plant import PlantParams
from metro_ato.service.closed_loop import run_service
from metro_ato.service.extensions import parse_extensions, random_extensions
from metro_ato.service.planner import MAX_OFF_PLAN_REPLANS, ReplanRequest, ServicePlanner
from metro_ato.service.schedule import service_schedule


def run(plans, trips=1, round_trip=False, **kwargs):
    planner = ServicePlanner(plans, service_schedule(plans, trips, round_trip, 60.0))
    return planner, run_service(planner, plans["up"].template.vehicle, PlantParams(), **kwargs)


def deviations(run_):
    return ([s["arrival_s"] - s["timetable_arrival_s"] for s in run_.stations],
            [s["departure_s"] - s["timetable_departure_s"] for s in run_.stations])


def test_three_stations_by_timetable(service_plans):
    planner, r = run({"up": service_plans["up"]})
    assert r.outcome == "arrived" and len(r.stations) == 2
    arrivals, departures = deviations(r)
    assert max(map(abs, arrivals + departures)) < 1.0
    assert max(abs(s["stop_error_m"]) for s in r.stations) < 0.1
    for s in r.stations:   # energy within 1 % of the plan, section by section
        assert s["energy_j"] == pytest.approx(s["planned_energy_j"], rel=0.01)
    kinds = [e[0] for e in r.events]
    assert kinds == ["doors-closed", "departure", "arrival", "doors-open"] * 2
    assert not r.replans   # on time: nothing to re-plan
    # the train held its brake through the dwell: it left after the timetable, not before
    assert r.stations[1]["departure_s"] >= r.stations[1]["timetable_departure_s"]
    assert r.stations[1]["departure_s"] - r.stations[0]["arrival_s"] >= 30.0 - 1e-9


def test_a_late_departure_is_made_up_by_a_replan(service_plans):
    plans = {"up": service_plans["up"]}
    extension = {1: 4.0}    # 4 s more at stop 2: the last section has the slack for it
    _, late = run(plans, extensions=extension, replanning=False)
    planner, caught = run(plans, extensions=extension)
    assert deviations(late)[0][-1] == pytest.approx(4.0, abs=1.0)
    assert abs(deviations(caught)[0][-1]) < 1.0
    (replan,) = planner.replans
    assert replan.reason == "late departure" and replan.at_stop and replan.leg == 1
    assert caught.stations[1]["energy_j"] > late.stations[1]["energy_j"]
    kinds = [e[0] for e in caught.events]
    assert "dwell-extended" in kinds and "departure-moved" in kinds


def test_a_moved_departure_awaits_its_replan(service_plans):
    """`awaits_replans` (the graph's lockstep): from the step before the doors close the trip
    asks to wait until the leg has a section planned for the moved departure."""
    from metro_ato.service.closed_loop import section_end_s
    from metro_ato.service.line_trip import LineTrip
    from metro_ato.plant.train_plant import TrainPlant

    plans = {"up": service_plans["up"]}
    planner = ServicePlanner(plans, service_schedule(plans, 1, False, 60.0))
    params = PlantParams()
    plant = TrainPlant(plans["up"].template.vehicle, plans["up"].journey.line, params,
                       rng=np.random.default_rng(1))

    ends = {}

    def section_of(leg):
        s = planner.section(leg)
        if (leg, s.revision) not in ends:
            ends[leg, s.revision] = section_end_s(s.profile, params.dt_s)
        return s.departure_s, ends[leg, s.revision]

    trip = LineTrip({"up": plant}, planner.schedule, section_of, {1: 4.0},
                    awaits_replans=True)
    trip.start()
    planned_a = planner.section(0).profile.a_mps2   # driven open loop: the plan's own commands
    waited = None
    while trip.leg == 0:
        if trip.awaiting_replan():
            waited = trip.service_time_s
            break
        a_cmd = -1.0 if trip.trip.outcome == "arrived" else planned_a[
            min(max(trip.k, 0), len(planned_a) - 1)]
        trip.step_with(float(a_cmd), trip.k)
    assert waited is not None, "the moved departure did not wait"
    departure = next(f["departure_s"] for k, _, f in trip.take_events()
                     if k == "departure-moved")
    assert waited >= departure - trip.lead_s - 2 * trip.dt_s - 1e-9
    assert trip.leg == 0 and trip.awaiting_replan()    # still: the re-plan is not in
    planner.replan(ReplanRequest(1, "late departure", departure,
                                 planner.schedule.legs[1].start_m, 0.0))
    assert not trip.awaiting_replan()                  # in: the doors may close


def test_the_return_trip(service_plans):
    planner, r = run(service_plans, round_trip=True)
    assert r.outcome == "arrived" and len(r.stations) == 4
    assert [s["journey"] for s in r.stations] == [0, 0, 1, 1]
    assert r.stations[1]["to_stop"] == r.stations[2]["from_stop"]
    arrivals, departures = deviations(r)
    assert max(map(abs, arrivals + departures)) < 1.0
    assert max(abs(s["stop_error_m"]) for s in r.stations) < 0.1
    # the layover: the down journey leaves 60 s after the up journey's timetabled arrival
    assert planner.schedule.legs[2].min_dwell_s == pytest.approx(30.0)
    layover = r.stations[2]["timetable_departure_s"] - r.stations[1]["timetable_arrival_s"]
    assert layover == pytest.approx(60.0)
    # the down journey runs back along the reversed line: from stop 3 to stop 1
    down = planner.schedule.legs[2:]
    assert [leg.direction for leg in down] == ["down", "down"]
    assert np.isclose(down[-1].end_m, service_plans["down"].journey.line.length_m
                      - service_plans["up"].legs[0].start_m)


def test_bad_dwell_extension_is_rejected(service_plans):
    with pytest.raises(ParameterError, match=r"7:10.*a departure number in \[0, 1\]"):
        run({"up": service_plans["up"]}, extensions={7: 10.0})


@pytest.mark.parametrize("text", ["4", "x:3", "4:-1", "4:nan", "-1:5"])
def test_bad_extension_text_is_rejected(text):
    with pytest.raises(ParameterError, match="STOP:SECONDS"):
        parse_extensions(text)


def test_extensions_given_and_random():
    assert parse_extensions("4:20, 2:5,4:1") == {4: 21.0, 2: 5.0}
    a = random_extensions(200, 0.1, 30.0, seed=3)
    assert a == random_extensions(200, 0.1, 30.0, seed=3) and 0 not in a
    assert 8 <= len(a) <= 35 and all(0.0 < s <= 30.0 for s in a.values())


def test_a_section_is_switched_to_without_a_jump_in_the_reference(service_plans):
    from metro_ato.control.registry import make_controller
    from metro_ato.control.supervision import Supervisor
    from metro_ato.service.closed_loop import switch_section

    planner = ServicePlanner({"up": service_plans["up"]},
                             service_schedule({"up": service_plans["up"]}))
    plan = service_plans["up"]
    section = planner.section(0)
    line = plan.journey.line
    supervisor = Supervisor(make_controller("atsmc-dob", 0.8, 0.2, 0.01), section.profile,
                            plan.template.vehicle, line, 0.01, 30)
    p = section.profile
    k = len(p.t_s) // 3
    t, s, v = float(p.t_s[k]), float(p.s_m[k]), float(p.v_mps[k])
    # a re-plan from the train's exact state mid-leg: its section starts at t, not at 0
    mid = planner.replan(planner.off_plan_replan(0, 0.0, t, s, v))[0]
    assert mid.profile.t_s[0] == pytest.approx(t) and mid.profile.v_mps[0] == pytest.approx(v)
    assert switch_section(supervisor, mid.profile, t, s, v) == "tracking"
    s_ref, v_ref = supervisor.reference_at(t)
    assert s_ref == pytest.approx(s, abs=0.05) and v_ref == pytest.approx(v, abs=0.05)
    # a train 50 m behind the new section: a recovery reference from where it is
    assert switch_section(supervisor, mid.profile, t + 5.0, s - 50.0, v) == "recovering"
    s_ref, v_ref = supervisor.reference_at(t + 5.0)
    assert s_ref == pytest.approx(s - 50.0, abs=0.05) and v_ref == pytest.approx(v, abs=0.05)


def test_repeated_journeys_are_round_trips(service_plans):
    with pytest.raises(ParameterError, match="trips = 2 is not allowed"):
        service_schedule({"up": service_plans["up"]}, 2, False)
    schedule = service_schedule(service_plans, 2, True, 60.0)
    assert schedule.directions == ("up", "down", "up", "down") and len(schedule.legs) == 8
    for a, b in zip(schedule.legs, schedule.legs[1:]):   # each leg starts where the last ended
        line = service_plans[a.direction].journey.line
        end = a.end_m if a.direction == b.direction else line.length_m - a.end_m
        assert b.start_m == pytest.approx(end) and b.departure_s > a.arrival_s


def test_off_plan_replans_are_limited_per_leg(service_plans):
    """The core loop and the graph's planner ask for an off-plan re-plan the same way: none
    at or before the departure, MAX_OFF_PLAN_REPLANS per leg at most, the speed floored at 0."""
    plans = {"up": service_plans["up"]}
    planner = ServicePlanner(plans, service_schedule(plans, 1, False, 60.0))
    assert planner.off_plan_replan(0, 10.0, 0.0, 5.0, 1.0) is None
    asked = [planner.off_plan_replan(0, 10.0, 20.0, 300.0, -0.1)
             for _ in range(MAX_OFF_PLAN_REPLANS + 1)]
    assert asked[-1] is None and all(r is not None for r in asked[:-1])
    assert asked[0] == ReplanRequest(0, "off plan", 30.0, 300.0, 0.0, 10.0)
    assert planner.off_plan_replan(1, 10.0, 20.0, 300.0, 1.0) is not None   # another leg
