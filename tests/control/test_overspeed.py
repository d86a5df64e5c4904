"""The supervisor's overspeed guard (control/overspeed.py): whatever the controller asks, the
train stays under the safety limit and the ATP never brakes; a controller on its plan is left
alone."""
from __future__ import annotations

import math
import os

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from metro_ato.control.base import STATUS_OK, Command
from metro_ato.control.overspeed import GUARD_MARGIN_MPS, guard_for
from metro_ato.control.registry import make_controller
from metro_ato.control.smc import LineResistance
from metro_ato.control.supervision import CODE_GUARDED, Supervisor
from metro_ato.io import load_interval, load_train
from metro_ato.model.tables import TrainTables
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.safety.limits import section_limits

DT = 0.01
YIZHUANG = ("ttobench:CN_Songjiazhuang_Yizhuang", "ttobench:CN_Beijing_Subway")


def _train(name: str | None, stops: tuple[int, int] | None):
    if name is None:
        return load_train(), load_interval()
    line, train = YIZHUANG
    return load_train(train), load_interval(line, *stops)


def _runaway(vehicle, line, delay_s: float, lag_s: float, guarded: bool,
             seconds: float = 120.0):
    """Full traction for `seconds` (as far as the drive gives it) against the plant with
    its ATP, capped by the guard when `guarded`: (lowest W - v, ATP events, steps capped)."""
    limits = section_limits(vehicle, line)
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay_s, lag_s=lag_s, dt_s=DT),
                       limits=limits)
    guard = guard_for(vehicle, line, delay_s, lag_s, DT)
    state = plant.reset()
    lowest, capped = math.inf, 0
    for _ in range(int(seconds / DT)):
        s, v = state.s_m, state.v_mps
        if s >= line.length_m - 150.0:
            break
        u = 5.0
        if guarded:
            u = guard.cap(s, v, 5.0)
            capped += u < 5.0
        guard.issue(s, v, u)
        state = plant.step(u)
        lowest = min(lowest, float(limits.safety.at(state.s_m)) - state.v_mps)
    return lowest, plant.atp_events, capped


@pytest.mark.parametrize("name, stops", [(None, None), ("yizhuang", (2, 3)),
                                         ("yizhuang", (12, 13))])
@pytest.mark.parametrize("delay, lag", [(0.5, 0.1), (1.2, 0.4)])
def test_full_traction_under_the_guard_stays_under_the_safety_limit(name, stops, delay, lag):
    vehicle, line = _train(name, stops)
    free_margin, free_atp, _ = _runaway(vehicle, line, delay, lag, guarded=False)
    assert free_margin < 0.0 and free_atp  # the runaway crosses the limit unguarded
    margin, atp, capped = _runaway(vehicle, line, delay, lag, guarded=True)
    assert atp == [] and capped > 0
    assert margin >= 0.0


def test_far_under_the_limit_the_command_is_left_alone(qingdao):
    vehicle, line, limits = qingdao
    guard = guard_for(vehicle, line, 1.2, 0.4, DT)
    for u in (-1.0, 0.0, 0.3, 1.0):
        assert guard.cap(500.0, 5.0, u) == u


def test_at_the_limit_the_guard_brakes(qingdao):
    vehicle, line, limits = qingdao
    guard = guard_for(vehicle, line, 0.8, 0.2, DT)
    s = 1000.0
    v = float(limits.safety.at(s)) - 0.5 * GUARD_MARGIN_MPS  # inside the margin
    hold = -LineResistance(TrainTables(vehicle, line)).at(s, v)  # what holds the speed
    for _ in range(200):  # steady: the commands in flight hold the speed
        guard.issue(s, v, hold)
    assert guard.cap(s, v, 1.0) < hold


class _Greedy:
    """A controller that asks for full traction whatever happens, and records what the
    supervisor says it sent."""
    name = "greedy"

    def __init__(self, delay_s: float, lag_s: float) -> None:
        self.params = make_controller("pid", delay_s, lag_s, DT).params
        self.sent: list[float] = []

    def reset(self) -> None:
        self.sent = []

    def step(self, t_s, s_m, v_mps, reference) -> Command:
        return Command(2.0, STATUS_OK)

    def issued(self, u_mps2: float) -> None:
        self.sent.append(u_mps2)


def test_the_supervisor_caps_reports_and_tells_the_controller(qingdao, reference_153):
    vehicle, line, limits = qingdao
    controller = _Greedy(0.8, 0.2)
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.8, lag_s=0.2, dt_s=DT),
                       limits=limits)
    guard = guard_for(vehicle, line, 0.8, 0.2, DT)
    supervisor = Supervisor(controller, reference_153, vehicle, line, DT, 30, guard)
    state = plant.reset()
    codes = []
    for k in range(int(90.0 / DT)):
        a = supervisor.command(k, k * DT, state.s_m, state.v_mps, True,
                               plant.emergency_braking)
        codes.append(supervisor.code)
        state = plant.step(a)
    assert plant.atp_events == []
    assert CODE_GUARDED in codes and supervisor.guarded_steps == codes.count(CODE_GUARDED)
    assert len(controller.sent) == supervisor.guarded_steps
    assert all(u < 2.0 for u in controller.sent)
    kinds = [e[0] for e in supervisor.take_events()]
    assert "overspeed-guard" in kinds


def test_a_controller_on_its_plan_is_never_capped(scenario, planned_147):
    from metro_ato.control import run_closed_loop

    vehicle, line, limits = scenario
    for delay, lag in ((0.5, 0.1), (1.2, 0.4)):
        plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay, lag_s=lag), limits=limits)
        controller = make_controller("atsmc-dob", delay, lag, envelope=plant.nominal_tables)
        guarded = run_closed_loop(planned_147, controller, plant, limit=limits.safety)
        assert guarded.summary()["guarded_steps"] == 0
        free = run_closed_loop(planned_147, make_controller(
            "atsmc-dob", delay, lag, envelope=plant.nominal_tables), plant,
            limit=limits.safety, guard=False)
        assert np.array_equal(guarded.a_cmd_mps2, free.a_cmd_mps2)


GUARD_EXAMPLES = settings(max_examples=int(os.environ.get("GUARD_EXAMPLES", "16")),
                          deadline=None, derandomize=True, database=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                 HealthCheck.too_slow])


@GUARD_EXAMPLES
@given(factor=st.floats(1.0, 1.35), delay=st.sampled_from([0.0, 0.5, 0.8, 1.2, 1.5]),
       lag=st.floats(0.05, 0.5), name=st.sampled_from(["atsmc-dob", "atsmc", "stsmc", "pid"]))
def test_a_guarded_run_that_overspeeds_its_plan_stays_under_the_limit(
        scenario, reference_153, factor, delay, lag, name):
    """The coast reference scaled up in speed (the controller asked to overspeed); the
    nominal train: no ATP brake, never above the safety limit."""
    from metro_ato.control import run_closed_loop
    from metro_ato.profile import SpeedProfile

    vehicle, line, limits = scenario
    ref = reference_153
    profile = SpeedProfile(ref.t_s / factor, ref.s_m, ref.v_mps * factor,
                           ref.a_mps2 * factor * factor, ref.mode, dict(ref.meta))
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay, lag_s=lag), limits=limits)
    ctrl = make_controller(name, delay, lag, envelope=plant.nominal_tables)
    result = run_closed_loop(profile, ctrl, plant, max_overrun_s=20.0, limit=limits.safety)
    summary = result.summary()
    event(f"guarded: {summary['guarded_steps'] > 0}")
    assert plant.atp_events == []
    assert summary["min_safety_margin_mps"] >= 0.0
