"""A line service through the node graph in one process: three stations by timetable (equal
to the core loop), a late departure made up by the planner's re-plan (one that takes longer in
wall time than the lockstep dwell: the departure waits for it), a re-plan that fails, the
return trip. The planner node's `plan_service` is served the session's plans
(`service_plans`, tests/conftest.py: planning is tested in tests/journey and tests/service)."""
from __future__ import annotations

import pytest

from metro_ato.analysis.service_report import read_service, service_kpis
from metro_ato.errors import InfeasibleError
from tests.conftest import SERVICE_STOPS, release_domain_id, reserve_test_domain

pytestmark = pytest.mark.dds  # every test here starts DDS participants

SERVICE = dict(line_file="ttobench:CN_Songjiazhuang_Yizhuang",
               train_file="ttobench:CN_Beijing_Subway", service=True,
               from_stop=SERVICE_STOPS[0], to_stop=SERVICE_STOPS[1], layover_s=20.0)


@pytest.fixture
def run_service_graph(tmp_path, monkeypatch, service_plans):
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    import metro_ato.nodes.service_planning as service_planning
    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.graph import GraphRun
    from metro_ato.service.planner import ServicePlanner
    from metro_ato.service.schedule import service_schedule

    def cached(journeys, template, trips=1, round_trip=False, layover_s=120.0):
        plans = {d: service_plans[d] for d in journeys}
        assert [j.name for j in journeys.values()] == [p.journey.name for p in plans.values()]
        return ServicePlanner(plans, service_schedule(plans, trips, round_trip, layover_s))

    monkeypatch.setattr(service_planning, "plan_service", cached)

    def run(**fields):
        domain = reserve_test_domain()
        context = Context()
        rclpy.init(context=context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        mcap = tmp_path / f"run{len(list(tmp_path.iterdir()))}.mcap"
        graph = GraphRun(Scenario(**{**SERVICE, **fields}), context, str(mcap),
                         clock_from_recorder=True)   # as run_ato.py builds it
        try:
            outcome = graph.run_trip(trip_timeout_s=600.0)
            plant = graph.nodes["train_plant"]
            planner = graph.nodes["profile_planner"].service.planner
            published = plant.trips.trip.steps + 1
        finally:
            graph.close()
            rclpy.shutdown(context=context)
            release_domain_id(domain)
        rec = read_service(str(mcap))
        return outcome, service_kpis(rec), planner, published, [e["event"] for e in rec.events]

    return run


def arrivals(kpis):
    return [s["arrival_deviation_s"] for s in kpis["stations"]]


def test_three_stations_there_and_back_a_late_departure_made_up(run_service_graph,
                                                                monkeypatch):
    """Up with 4 s more dwell at stop 5 (the planner re-plans, the terminus is on time), back
    down by timetable; every leg is the core loop's exactly. The
    re-plan is slowed to 3 s of wall time, more than the whole lockstep dwell takes: the
    departure waits for it."""
    import time

    from metro_ato.plant.train_plant import PlantParams
    from metro_ato.service.closed_loop import run_service
    from metro_ato.service.planner import ServicePlanner

    replan = ServicePlanner.replan

    def slow(self, request):
        time.sleep(3.0)
        return replan(self, request)

    monkeypatch.setattr(ServicePlanner, "replan", slow)
    outcome, kpis, planner, published, events = run_service_graph(round_trip=True,
                                                                  dwell_extensions="1:4")
    assert outcome == "arrived" and kpis["legs_run"] == 4
    stations = kpis["stations"]
    assert [s["direction"] for s in stations] == ["up", "up", "down", "down"]
    assert stations[1]["departure_deviation_s"] > 3.5          # the extension
    assert abs(stations[1]["arrival_deviation_s"]) < 1.5       # made up
    assert kpis["replans"] >= 1 and "late departure" in kpis["replan_reasons"]
    assert kpis["replan_latency_max_s"] > 3.0
    assert "departure-moved" in events and "replan-missed" not in events
    assert "readers-missing" not in events  # the controller reported its line: no timeout
    assert max(abs(s["arrival_deviation_s"]) for s in stations[2:]) < 1.0
    assert kpis["max_stop_error_m"] < 0.1
    assert kpis["states_recorded"] == published   # nothing lost on the way to the MCAP
    # lockstep is exact: the graph drove what the core loop drives on the same plans, the
    # re-planned leg included (the same policy: a re-plan at departure-moved)
    core = run_service(ServicePlanner(planner.plans, planner.schedule),
                       planner.plans["up"].template.vehicle,
                       PlantParams(delay_s=0.8, lag_s=0.2), controller="atsmc-dob",
                       extensions={1: 4.0})
    assert len(core.stations) == 4 and [r.reason for r in core.replans] == ["late departure"]
    for leg in range(4):
        graph_station, core_station = stations[leg], core.stations[leg]
        assert graph_station["arrival_deviation_s"] == pytest.approx(
            core_station["arrival_s"] - core_station["timetable_arrival_s"], abs=1e-9)
        assert graph_station["stop_error_m"] == pytest.approx(core_station["stop_error_m"],
                                                              abs=1e-9)
        assert graph_station["energy_kJ"] == pytest.approx(core_station["energy_j"] / 1e3,
                                                           rel=1e-9)
        planned_kJ = (planner.section(leg).energy_j / 1e3 if leg == 1   # the re-planned leg
                      else graph_station["planned_energy_kJ"])
        assert abs(graph_station["energy_kJ"] / planned_kJ - 1) < 0.01


def test_a_failed_replan_keeps_the_train_on_its_reference(run_service_graph, monkeypatch):
    from metro_ato.service.planner import ServicePlanner

    def fail(*_args, **_kwargs):
        raise InfeasibleError("injected: the re-plan fails")

    monkeypatch.setattr(ServicePlanner, "replan", fail)
    outcome, kpis, _, _, events = run_service_graph(dwell_extensions="1:4")
    assert outcome == "arrived" and kpis["legs_run"] == 2
    assert kpis["replans"] == 0 and kpis["replans_failed"] >= 1
    assert "replan-missed" in events   # the departure did not wait on: it went as planned
    assert kpis["terminus_deviation_s"] == pytest.approx(4.0, abs=1.0)   # not made up
    assert kpis["max_stop_error_m"] < 0.1
