"""The core trip (plant/trip.py) the closed loop and the plant node share: the departure lead,
the end of the trip, and the command watchdog, tested directly."""
from __future__ import annotations

import pytest

from metro_ato.errors import ParameterError
from metro_ato.io import load_interval, load_train
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.plant.trip import (
    ARRIVED,
    EMERGENCY_NONE,
    EMERGENCY_WATCHDOG,
    OFFER_FRESH,
    OFFER_IGNORED,
    OFFER_STALE,
    OVERRUN,
    PlantTrip,
    departure_lead_s,
)


@pytest.fixture(scope="module")
def train_and_line():
    return load_train(), load_interval()


def make_trip(train_and_line, **kwargs):
    vehicle, line = train_and_line
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.5, lag_s=0.1))
    return PlantTrip(plant, **kwargs)


def test_the_lead_starts_before_the_departure_and_nothing_moves_before_it(train_and_line):
    trip = make_trip(train_and_line)
    trip.depart(0.0, 0.0, end_time_s=10.0)
    lead = trip.lead_steps
    assert lead == round(departure_lead_s(trip.plant.params) / trip.dt_s) == 100
    assert trip.k == -lead and trip.steps == 0   # `steps` count from the lead's first
    for _ in range(lead):
        state = trip.step_with(0.5, trip.k)  # full effort against the holding brake
        assert state.v_mps == 0.0
    assert trip.k == 0 and len(trip.states) == 1 and len(trip.commands) == 0
    assert trip.steps == lead
    trip.step_with(0.5, 0)
    assert trip.plant.state.v_mps > 0.0 and len(trip.commands) == 1


def test_a_trip_arrives_after_the_dwell_at_the_stop_not_before_the_reference_ends(
        train_and_line):
    trip = make_trip(train_and_line, dwell_s=0.5)
    trip.depart(0.0, 0.0, end_time_s=20.0, lead_s=0.0)
    while trip.plant.state.v_mps < 3.0:
        trip.step_with(0.5, trip.k)
    while trip.plant.state.v_mps > 0.0:
        trip.step_with(-1.0, trip.k)
    stopped_at = trip.k
    assert stopped_at * trip.dt_s < 20.0   # at rest before the reference ends
    while not trip.finished:
        trip.step_with(-1.0, trip.k)
    assert trip.outcome == ARRIVED
    assert (trip.k - 1) * trip.dt_s == pytest.approx(20.0)    # held until the reference's end
    assert trip.still == trip.k - stopped_at  # the final standstill, counted from the stop


def test_a_train_that_never_stops_overruns(train_and_line):
    trip = make_trip(train_and_line, max_overrun_s=1.0)
    trip.depart(0.0, 0.0, end_time_s=2.0, lead_s=0.0)
    while not trip.finished:
        trip.step_with(0.3, trip.k)
    assert trip.outcome == OVERRUN
    assert trip.k == trip.max_steps == round(3.0 / trip.dt_s) + 1


def test_the_watchdog_holds_the_last_command_then_brakes_then_resumes(train_and_line):
    trip = make_trip(train_and_line, watchdog_hold_s=0.05, watchdog_brake_mps2=1.0)
    trip.depart(0.0, 0.0, end_time_s=60.0, lead_s=0.0)
    for _ in range(300):
        trip.step_with(0.4, trip.k)
    trip.take_events()
    for _ in range(trip.hold_steps - 1):    # within the hold: the last command
        trip.step_without()
    assert trip.last_command == 0.4 and trip.k - trip.fresh_step == trip.hold_steps
    assert not trip.watchdog_braking and trip.emergency == EMERGENCY_NONE
    trip.step_without()   # past the hold: the safe brake
    assert trip.watchdog_braking and trip.emergency == EMERGENCY_WATCHDOG
    assert [kind for kind, _ in trip.take_events()] == ["watchdog-brake"]
    for _ in range(300):
        trip.step_without()
    assert trip.plant.state.actuator_mps2 == pytest.approx(-1.0, abs=1e-3)
    trip.step_with(0.2, trip.k)
    assert not trip.watchdog_braking
    assert [kind for kind, _ in trip.take_events()] == ["commands-resumed"]


def test_a_train_held_by_the_watchdog_has_not_arrived(train_and_line):
    trip = make_trip(train_and_line, dwell_s=0.1, watchdog_hold_s=0.0)
    trip.depart(0.0, 0.0, end_time_s=0.5, lead_s=0.0)
    for _ in range(100):
        trip.step_with(0.4, trip.k)
    for _ in range(2000):  # braked to a standstill and held there, far past the reference
        trip.step_without()
    assert trip.plant.state.v_mps == 0.0 and trip.watchdog_braking and not trip.finished
    trip.step_with(-0.5, trip.k)
    for _ in range(20):
        trip.step_with(-0.5, trip.k)
    assert trip.outcome == ARRIVED


def test_offer_judges_commands_of_a_paced_trip(train_and_line):
    trip = make_trip(train_and_line, watchdog_hold_s=0.3)
    trip.depart(0.0, 0.0, end_time_s=60.0, lead_s=0.0)
    for _ in range(100):
        trip.step_with(0.3, trip.k)
    assert trip.offer(trip.k) == OFFER_FRESH
    assert trip.offer(trip.k + 1) == OFFER_IGNORED           # from the future
    assert trip.offer(trip.fresh_step) == OFFER_IGNORED      # not newer than the one held
    trip.step_held(0.3)
    for _ in range(40):
        trip.step_without()
    assert trip.offer(trip.k - trip.hold_steps) == OFFER_STALE
    assert trip.offer(trip.k - trip.hold_steps + 1) == OFFER_FRESH


def test_the_atp_emergency_brake_is_an_event(train_and_line):
    vehicle, line = train_and_line
    trip = PlantTrip(TrainPlant(vehicle, line, PlantParams(delay_s=0.5, lag_s=0.1)))
    trip.depart(0.0, 0.0, end_time_s=200.0, lead_s=0.0)
    while not trip.plant.atp_events and not trip.finished:
        trip.step_with(1.0, trip.k)   # full traction until the ATP intervenes
    kinds = [kind for kind, _ in trip.take_events()]
    assert kinds == ["atp-emergency-brake"]


@pytest.mark.parametrize("field, value", [("dwell_s", -1.0), ("max_overrun_s", float("nan")),
                                          ("watchdog_hold_s", 11.0),
                                          ("watchdog_brake_mps2", 0.0)])
def test_bad_trip_settings_are_rejected(train_and_line, field, value):
    with pytest.raises(ParameterError, match=f"PlantTrip.{field}"):
        make_trip(train_and_line, **{field: value})
