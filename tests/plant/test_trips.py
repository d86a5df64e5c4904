"""The plant's trips in a run (plant/trips.py), the plant node's core, tested directly: what it
takes in between trips only, what a departure waits for, the profile's digest kept with the
profile, and /clock across trips."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.io import load_interval, load_train
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.plant.trip import PlantTrip
from metro_ato.plant.trips import TripSequence
from metro_ato.profile import SpeedProfile

TRIP_ARGS = (0.5, 0.0, 0.3, 1.0)   # dwell, max overrun, watchdog hold, watchdog brake


@pytest.fixture(scope="module")
def train_and_line():
    return load_train(), load_interval()


def plant_of(train_and_line) -> TrainPlant:
    vehicle, line = train_and_line
    return TrainPlant(vehicle, line, PlantParams(delay_s=0.1, lag_s=0.1))


def standing_profile(line, end_s: float = 1.0, shift_m: float = 0.0) -> SpeedProfile:
    """A profile from the interval's first to its last station, at rest at both ends (a
    train that holds still on it overruns `end_s` + max overrun after the departure)."""
    start_m, stop_m = line.stations[0].position_m, line.stations[-1].position_m
    t = np.array([0.0, end_s / 2, end_s])
    s = np.array([start_m, (start_m + stop_m) / 2, stop_m]) + shift_m
    return SpeedProfile(t, s, np.array([0.0, 1.0, 0.0]), np.zeros(3), np.ones(3))


def run_to_the_end(trip) -> None:
    while not trip.finished:
        trip.step_with(-1.0, trip.k)   # held at the station: the trip overruns


def test_the_departure_waits_for_line_data_and_a_profile_of_this_interval(train_and_line):
    _, line = train_and_line
    trips = TripSequence(TRIP_ARGS)
    assert trips.blocker() == ("line data", None)
    trips.plant = plant_of(train_and_line)
    assert trips.blocker() == ("a profile", None)
    assert trips.take_profile(standing_profile(line, shift_m=100.0))
    waiting, refused = trips.blocker()
    assert waiting is None and refused.startswith("the profile runs from 100.0 m")
    assert trips.take_profile(standing_profile(line))
    assert trips.blocker() == (None, None)
    assert not trips.departure_due and trips.request_departure() and trips.departure_due


def test_the_digest_is_computed_once_when_the_profile_is_taken(train_and_line, monkeypatch):
    _, line = train_and_line
    profile = standing_profile(line)
    digest = profile.digest()
    calls = []
    real = SpeedProfile.digest
    monkeypatch.setattr(SpeedProfile, "digest", lambda self: calls.append(self) or real(self))
    trips = TripSequence(TRIP_ARGS)
    trips.plant = plant_of(train_and_line)
    assert trips.profile_digest is None
    trips.take_profile(profile)
    for _ in range(5):   # what the departure gate polls while it waits
        assert trips.profile_digest == digest and trips.blocker() == (None, None)
    trips.start()
    assert calls == [profile] and trips.profile_digest == digest


def test_a_running_trip_keeps_its_train_and_profile_and_ignores_departures(train_and_line):
    _, line = train_and_line
    trips = TripSequence(TRIP_ARGS)
    trips.plant = plant_of(train_and_line)
    first = standing_profile(line)
    trips.take_profile(first)
    assert (trips.departed, trips.running, trips.finished, trips.outcome) == (
        False, False, False, "waiting")
    trips.request_departure()
    trip = trips.start()
    assert not trips.depart_requested and trips.running and trips.outcome == "running"
    assert trip.plant is trips.plant and trip.end_time_s == pytest.approx(1.0, abs=0.02)
    assert not trips.take_profile(standing_profile(line, end_s=2.0))
    assert trips.profile is first and not trips.request_departure()
    assert not trips.departure_due
    run_to_the_end(trip)
    assert trips.finished and trips.departed and trips.outcome == "overrun"
    second = standing_profile(line, end_s=2.0)
    assert trips.take_profile(second) and trips.profile is second
    assert trips.request_departure() and trips.departure_due


def test_clock_runs_on_across_trips_and_each_trip_counts_its_own_steps(train_and_line):
    _, line = train_and_line
    trips = TripSequence(TRIP_ARGS)
    trips.plant = plant_of(train_and_line)
    trips.take_profile(standing_profile(line))
    assert trips.states_published == 0
    first = trips.start()
    assert trips.count == 1 and trips.clock_steps == 0 == first.steps
    assert first.k == -first.lead_steps < 0   # the departure lead counts in `steps`
    run_to_the_end(first)
    assert first.steps == first.k + first.lead_steps
    assert trips.clock_steps == first.steps and trips.states_published == first.steps + 1
    # the next trip: a trip made by the caller (a line service's) is departed as it is
    own = PlantTrip(trips.plant, *TRIP_ARGS)
    own.depart(0.0, 0.0, end_time_s=0.5)
    assert trips.start(own) is own and trips.trip is own and trips.count == 2
    assert trips.clock_steps == first.steps + 1 and trips.states_published == 1
    own.step_with(-1.0, own.k)
    assert trips.clock_steps == first.steps + 2
