"""One trip of the plant, as the core closed loop and the plant node both run it.

A trip starts `lead_steps` before the timetabled departure at t = 0 while the train stands on
its holding brake (`TrainPlant.reset(hold_s=lead)`): the ATO knows its schedule and its
actuator, so it builds the traction effort up through the transport delay and the lag before
the brake releases (the usual start against the brake). Step k applies one command over
[t_k, t_k+1) (Eq. 27-31). The trip ends `arrived` once the train, having moved, has stood
still for `dwell_s` at or after the reference's end (the arrival time is the start of that
standstill, which may come before the reference's end), or `overrun` `max_overrun_s` after it.

The command watchdog: a step without a fresh command holds the last one; once none has come
for `watchdog_hold_s` the safe brake (`watchdog_brake_mps2`) applies until commands return. A
train held by the watchdog has not arrived, however long it stands. `offer` judges a command
of a trip paced by the wall clock (`--rate`): one computed on a state older than the hold is
stale and never applied.
"""
from __future__ import annotations

import math
from array import array

from mypy_extensions import mypyc_attr

from metro_ato.errors import require
from metro_ato.plant.train_plant import PlantParams, TrainPlant, TrainState

DEPARTURE_LAGS = 5.0  # traction built up over 5 tau before the brake releases (99.3 %)
RUNNING, ARRIVED, OVERRUN = "running", "arrived", "overrun"
EMERGENCY_NONE, EMERGENCY_WATCHDOG, EMERGENCY_ATP = 0, 1, 2  # train/state `emergency`
OFFER_IGNORED, OFFER_STALE, OFFER_FRESH = 0, 1, 2


def departure_lead_s(params: PlantParams) -> float:
    """How long before the departure the controller starts (and the holding brake holds):
    T_d + 5 tau, so the traction effort commanded ahead is 99.3 % built up at t = 0."""
    return params.delay_s + DEPARTURE_LAGS * params.lag_s


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class PlantTrip:
    """The plant's side of a trip: steps, the command watchdog, the end of the trip."""

    def __init__(self, plant: TrainPlant, dwell_s: float = 2.0, max_overrun_s: float = 60.0,
                 watchdog_hold_s: float = 0.3, watchdog_brake_mps2: float = 1.0) -> None:
        owner = "PlantTrip"
        for name, value, high in (("dwell_s", dwell_s, 600.0),
                                  ("max_overrun_s", max_overrun_s, 3600.0),
                                  ("watchdog_hold_s", watchdog_hold_s, 10.0)):
            require(math.isfinite(value) and 0.0 <= value <= high, name, value,
                    f"a time in [0, {high:g}] s", owner)
        require(math.isfinite(watchdog_brake_mps2) and 0.1 <= watchdog_brake_mps2 <= 2.0,
                "watchdog_brake_mps2", watchdog_brake_mps2, "a deceleration in [0.1, 2] m/s^2",
                owner)
        self.plant = plant
        dt = plant.params.dt_s
        self.dt_s = dt
        self.dwell_steps = max(1, int(round(dwell_s / dt)))
        self.max_overrun_s = max_overrun_s
        self.hold_steps = int(round(watchdog_hold_s / dt))
        self.watchdog_brake_mps2 = -watchdog_brake_mps2
        self.outcome = "waiting"
        self.finished = False        # arrived or overrun
        self.k = 0
        self.lead_steps = 0
        self.end_time_s = 0.0
        self.max_steps = 0
        self.still = 0
        self.moved = False
        self.last_command = 0.0
        self.fresh_step = 0
        self.watchdog_braking = False
        self.silent = False
        self.states: list[TrainState] = []
        self.commands = array("d")
        self.events: list[tuple[str, str]] = []
        self._atp_seen = 0
        self._v_mps = 0.0

    def depart(self, s0_m: float, v0_mps: float, end_time_s: float,
               lead_s: float | None = None) -> TrainState:
        """Start a trip from (s0, v0) whose reference ends at `end_time_s`; the first step is
        k = -lead_steps (`lead_s`, default `departure_lead_s`)."""
        lead = departure_lead_s(self.plant.params) if lead_s is None else lead_s
        require(math.isfinite(lead) and 0.0 <= lead <= 60.0, "lead_s", lead,
                "a lead in [0, 60] s", "PlantTrip.depart")
        dt = self.dt_s
        self.lead_steps = int(round(lead / dt))
        self.end_time_s = end_time_s
        # steps from t = 0 on (the lead once more: the overrun counts from the departure)
        self.max_steps = (int(math.ceil((end_time_s + self.max_overrun_s) / dt)) + 1
                          + self.lead_steps)
        self.k = -self.lead_steps
        self.outcome, self.finished = RUNNING, False
        self.still, self.moved = 0, False
        self.last_command, self.fresh_step = 0.0, self.k - 1
        self.watchdog_braking = self.silent = False
        self.commands = array("d")
        self._atp_seen = 0
        state = self.plant.reset(s0_m=s0_m, v0_mps=v0_mps, hold_s=self.lead_steps * dt)
        self._v_mps = state[2]
        self.states = [state]
        return state

    @property
    def steps(self) -> int:
        """Steps since the trip's first, the departure lead's (as a line service counts)."""
        return self.k + self.lead_steps

    @property
    def emergency(self) -> int:
        """What overrides the ATO now: EMERGENCY_ATP, EMERGENCY_WATCHDOG or EMERGENCY_NONE."""
        if self.plant.emergency_braking:
            return EMERGENCY_ATP
        return EMERGENCY_WATCHDOG if self.watchdog_braking else EMERGENCY_NONE

    def command_arrived(self, a_cmd_mps2: float, command_step: int) -> None:
        """A fresh command, computed for `command_step`: the one the watchdog holds."""
        self.last_command, self.fresh_step = a_cmd_mps2, command_step
        if self.silent or self.watchdog_braking:
            self.silent = self.watchdog_braking = False
            self.events.append(("commands-resumed", "commands arrive again: the controller "
                                "drives"))

    def step_with(self, a_cmd_mps2: float, command_step: int) -> TrainState:
        """Step k with a fresh command (computed for `command_step`)."""
        self.command_arrived(a_cmd_mps2, command_step)
        return self._advance(a_cmd_mps2)

    def step_held(self, a_cmd_mps2: float) -> TrainState:
        """Step k with a command that arrived fresh since the last step (`offer`)."""
        return self._advance(a_cmd_mps2)

    def step_without(self) -> TrainState:
        """Step k without a fresh command: the last one is held, then the safe brake."""
        if self.k - self.fresh_step < self.hold_steps:
            return self._advance(self.last_command)
        if not self.watchdog_braking:
            self.watchdog_braking = True
            self.events.append(("watchdog-brake", f"no command for {self.k - self.fresh_step}"
                                f" steps: safe brake {self.watchdog_brake_mps2:g} m/s^2"))
        brake = self.watchdog_brake_mps2
        return self._advance(self.last_command if self.last_command < brake else brake)

    def controller_silent(self, timeout_s: float) -> None:
        """The controller missed the lockstep timeout: from now on steps go without it."""
        if not self.silent:
            self.silent = True
            self.events.append(("controller-silent", f"no command for step {self.k} within "
                                f"{timeout_s:g} s: stepping at real-time pace without it"))

    def offer(self, command_step: int) -> int:
        """A command of a trip paced by the wall clock: OFFER_FRESH to apply, OFFER_STALE
        (computed on a state older than the watchdog hold: a controller working through a
        backlog), OFFER_IGNORED (from a future step or older than the one held)."""
        if command_step > self.k or command_step <= self.fresh_step:
            return OFFER_IGNORED
        if self.k - command_step >= self.hold_steps:
            return OFFER_STALE
        return OFFER_FRESH

    def take_events(self) -> list[tuple[str, str]]:
        """The (kind, message) events since the last call: watchdog, ATP, resumed commands."""
        events, self.events = self.events, []
        return events

    def _advance(self, a_cmd_mps2: float) -> TrainState:
        plant = self.plant
        v_before = self._v_mps
        state = plant.step(a_cmd_mps2)
        v_after = state[2]
        self._v_mps = v_after
        k = self.k
        self.k = k + 1
        if k >= 0:
            self.commands.append(a_cmd_mps2)
            self.states.append(state)
            if v_before > 0.0 or v_after > 0.0:
                self.still, self.moved = 0, True
            elif self.moved and not self.watchdog_braking:
                self.still += 1  # at rest after the departure
                if self.still >= self.dwell_steps and k * self.dt_s >= self.end_time_s:
                    self.outcome, self.finished = ARRIVED, True
            else:
                self.still = 0  # not yet departed, or held by the watchdog brake
            if not self.finished and self.k >= self.max_steps:
                self.outcome, self.finished = OVERRUN, True
        else:
            self.states[0] = state  # the state at t = 0 is the last of the lead
        if len(plant.atp_events) > self._atp_seen:
            for event in plant.atp_events[self._atp_seen:]:
                self.events.append(("atp-emergency-brake", (
                    f"true speed {event.v_mps:.3f} m/s could reach {event.peak_bound_mps:.3f} "
                    f"m/s against the EBI {event.supervised_mps:.3f} m/s ahead: emergency "
                    "brake to standstill")))
            self._atp_seen = len(plant.atp_events)
        return state
