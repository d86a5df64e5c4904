"""The supervision the closed loop and the controller node share (control/supervision.py):
stale input, the safe command, recovery after an override, tested directly."""
from __future__ import annotations

import math

import pytest

from metro_ato.control.registry import make_controller
from metro_ato.control.supervision import (
    CODE_STALE_REFERENCE,
    CODE_STALE_STATE,
    Supervisor,
)
from metro_ato.model.tables import TrainTables

DT = 0.01


@pytest.fixture
def supervisor(scenario, reference_153):
    vehicle, line, _ = scenario
    controller = make_controller("atsmc-dob", 0.8, 0.2, DT,
                                 envelope=TrainTables(vehicle, line))
    return Supervisor(controller, reference_153, vehicle, line, DT, stale_steps=30)


def follow(supervisor, t_s):
    """The reference state at t: a train exactly on its plan."""
    s, v = supervisor.reference_at(t_s)
    return s, v


def test_on_plan_the_supervisor_passes_the_controller_through(supervisor):
    for k in range(-50, 500):
        s, v = follow(supervisor, k * DT)
        a = supervisor.command(k, k * DT, s, v, True, False)
        assert math.isfinite(a) and supervisor.code in (0, 1, 3)
    assert supervisor.take_events() == []


def test_a_lost_measurement_is_answered_from_the_last_one_then_braked(supervisor):
    for k in range(1000):
        s, v = follow(supervisor, k * DT)
        supervisor.command(k, k * DT, s, v, True, False)
    k0 = 1000
    for k in range(k0, k0 + 30):   # lost, younger than the timeout: the last measurement
        supervisor.command(k, k * DT, 0.0, 0.0, False, False)
        assert supervisor.code != CODE_STALE_STATE
    a = supervisor.command(k0 + 30, (k0 + 30) * DT, 0.0, 0.0, False, False)
    assert supervisor.code == CODE_STALE_STATE and a < 0.0   # the safe command
    assert [e[0] for e in supervisor.take_events()] == ["stale-state"]
    s, v = follow(supervisor, (k0 + 31) * DT)
    supervisor.command(k0 + 31, (k0 + 31) * DT, s, v, True, False)
    assert supervisor.code != CODE_STALE_STATE
    assert [e[0] for e in supervisor.take_events()] == ["state-fresh"]


def test_after_an_override_far_off_the_plan_it_tracks_a_recovery_reference(supervisor):
    for k in range(3000):
        s, v = follow(supervisor, k * DT)
        supervisor.command(k, k * DT, s, v, True, False)
    s_stop, _ = follow(supervisor, 30.0)
    for k in range(3000, 3100):    # the ATP brakes the train to a standstill
        supervisor.command(k, k * DT, s_stop, 0.0, True, True)
    assert supervisor.take_events() == []
    supervisor.command(3100, 31.0, s_stop, 0.0, True, False)
    events = supervisor.take_events()
    assert [e[0] for e in events] == ["reference-recovered"]
    assert supervisor.time_offset_s == 31.0
    s_ref, v_ref = supervisor.reference_at(31.0)   # the recovery starts where the train is
    assert s_ref == pytest.approx(s_stop, abs=1.0) and v_ref == pytest.approx(0.0, abs=0.1)


def test_close_to_the_plan_an_override_only_restarts_the_controller(supervisor):
    for k in range(2000):
        s, v = follow(supervisor, k * DT)
        supervisor.command(k, k * DT, s, v, True, k in range(1500, 1510))
    assert supervisor.take_events() == [] and supervisor.time_offset_s == 0.0


def test_a_rejected_reference_gets_the_safe_command(supervisor):
    supervisor.hold_reference("the profile runs elsewhere")
    s, v = follow(supervisor, 10.0)
    a = supervisor.command(1000, 10.0, s, v, True, False)
    assert supervisor.code == CODE_STALE_REFERENCE and a < 0.0
    assert supervisor.take_events()[0][0] == "profile-rejected"


def test_an_implausible_measurement_is_no_recovery(supervisor):
    for k in range(2000):
        s, v = follow(supervisor, k * DT)
        supervisor.command(k, k * DT, s, v, True, k == 1999)
    a = supervisor.command(2000, 20.0, 1000.0, 1e300, True, False)
    assert [e[0] for e in supervisor.take_events()] == ["recovery-refused"]
    assert math.isfinite(a) and supervisor.time_offset_s == 0.0  # the plan is kept
