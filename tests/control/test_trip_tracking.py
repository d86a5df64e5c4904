"""A single trip's tracking (control/trip_tracking.py), the controller node's core, tested
directly: built once the line and a profile are in, a profile of another interval refused
(before and after a good one), and the plant's next trip started on a lower step."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.control.supervision import CODE_STALE_REFERENCE
from metro_ato.control.trip_tracking import TripTracking
from metro_ato.model.tables import TrainTables
from metro_ato.profile import SpeedProfile

DT = 0.01


@pytest.fixture
def tracking(scenario):
    vehicle, line, _ = scenario
    tracking = TripTracking("pid", 0.5, 0.5, DT, 30)
    tracking.set_line(vehicle, line, TrainTables(vehicle, line))
    return tracking


def shifted(profile: SpeedProfile, by_m: float) -> SpeedProfile:
    return SpeedProfile(profile.t_s, profile.s_m + by_m, profile.v_mps, profile.a_mps2,
                        profile.mode)


def test_nothing_is_tracked_until_the_line_and_a_profile_are_in(scenario, reference_153):
    vehicle, line, _ = scenario
    tracking = TripTracking("pid", 0.5, 0.5, DT, 30)
    assert tracking.build() is None and tracking.supervisor_at(0) is None
    tracking.profile = reference_153
    assert tracking.build() is None   # no line yet
    tracking.set_line(vehicle, line, TrainTables(vehicle, line))
    state, message = tracking.build()
    assert state == "ready" and message.startswith("tracking a 15")
    assert tracking.tracking == reference_153.digest()
    assert tracking.supervisor.profile is reference_153 and tracking.take_events() == []


def test_a_profile_of_another_interval_is_refused_before_the_first_good_one(tracking,
                                                                            reference_153):
    tracking.profile = shifted(reference_153, 100.0)
    state, message = tracking.build()
    assert state == "waiting" and message.startswith("profile rejected: the profile runs")
    assert tracking.supervisor is None and tracking.tracking is None
    events = tracking.take_events()
    assert [(kind, step) for kind, step, _, _ in events] == [("profile-rejected", 0)]
    assert events[0][3] == message.removeprefix("profile rejected: ")
    assert tracking.take_events() == []


def test_after_a_good_profile_a_refused_one_holds_the_reference(tracking, reference_153):
    tracking.profile = reference_153
    tracking.build()
    supervisor = tracking.supervisor
    tracking.profile = shifted(reference_153, 100.0)
    state, message = tracking.build()
    assert state == "holding" and message.startswith("profile rejected:")
    assert tracking.supervisor is supervisor and tracking.tracking == reference_153.digest()
    assert [e[0] for e in tracking.take_events()] == ["profile-rejected"]
    a_cmd = supervisor.command(100, 1.0, 1.0, 1.0, True, False)
    assert supervisor.code == CODE_STALE_REFERENCE and a_cmd < 0.0
    tracking.profile = reference_153    # a good one again: a new supervisor tracks it
    assert tracking.build()[0] == "ready" and tracking.supervisor is not supervisor


def test_a_lower_step_starts_the_plants_next_trip(tracking, reference_153):
    tracking.profile = reference_153
    tracking.build()
    supervisor = tracking.supervisor_at(100)
    supervisor.command(100, 1.0, float(np.interp(1.0, reference_153.t_s, reference_153.s_m)),
                       float(np.interp(1.0, reference_153.t_s, reference_153.v_mps)), True,
                       False)
    assert tracking.supervisor_at(101) is supervisor and supervisor.has_measurement
    reference = supervisor.reference
    assert tracking.supervisor_at(-50) is supervisor   # the next trip's departure lead
    assert not supervisor.has_measurement and supervisor.reference is not reference
