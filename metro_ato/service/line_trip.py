"""The plant's side of a line service: legs, stations, dwell, timetabled departures, events.

Each leg is a `PlantTrip` (plant/trip.py: the departure lead on the holding brake, the steps,
the watchdog, the arrival) on the plant of its direction's line, departing from its stop at
rest. Between legs the train stands at the station: the finished leg's trip keeps stepping
(the controller holds it on the brake) through the dwell. The next leg departs at

    max(timetabled departure, planned departure, arrival + least dwell) + dwell extension

(service time; the planned departure is the latest section's, a re-plan may move it), never
before the timetable. Its lead starts that much earlier: the doors close then. The step
counter `k` counts from each leg's departure, as a trip's does (`t_s = k dt` is the leg's own
time); `service_time_s` from the service's first departure.

Events (`take_events`: kind, message, fields): `arrival` (deviation from the timetable, stop
error), `doors-open`, `doors-closed`, `departure` (deviation), `dwell-extended`,
`departure-moved` (at the start of a dwell whose departure is more than `replan_threshold_s`
off the section's planned one: the planner re-plans on it), `replan-missed`,
`waiting-for-section`, and the trip's own (watchdog, ATP, silent controller).

With `awaits_replans`, a moved departure waits for its re-plan: `awaiting_replan()` is True
from the step before the doors would close until the leg has a section planned for that
departure or `give_up_replan()`; the plant node's lockstep pacing does not step meanwhile, so
the re-plan costs no simulated time, as in the core loop (`service.closed_loop`).
"""
from __future__ import annotations

import math
from typing import Any, Callable

from metro_ato.service.extensions import check_extensions
from metro_ato.plant.train_plant import TrainPlant, TrainState
from metro_ato.plant.trip import ARRIVED, OVERRUN, PlantTrip, departure_lead_s
from metro_ato.service.schedule import ServiceSchedule

SectionInfo = tuple[float, float]   # (planned departure [service s], reference end [leg s])


class LineTrip:
    """A service over `schedule` on `plants` {direction: TrainPlant}; see the module doc.
    `section_of(leg)` gives the (planned departure, reference end) of a leg, or None while it
    has no section; `extensions` {service leg: s} lengthen the dwell before that leg."""

    def __init__(self, plants: dict[str, TrainPlant], schedule: ServiceSchedule,
                 section_of: Callable[[int], SectionInfo | None],
                 extensions: dict[int, float] | None = None, dwell_s: float = 2.0,
                 max_overrun_s: float = 60.0, watchdog_hold_s: float = 0.3,
                 watchdog_brake_mps2: float = 1.0, replan_threshold_s: float = 1.0,
                 awaits_replans: bool = False) -> None:
        self.plants, self.schedule, self.section_of = plants, schedule, section_of
        self.replan_threshold_s, self.awaits_replans = replan_threshold_s, awaits_replans
        self.extensions = dict(extensions or {})
        check_extensions(self.extensions, len(schedule.legs))
        self._trip_args = (dwell_s, max_overrun_s, watchdog_hold_s, watchdog_brake_mps2)
        plant = next(iter(plants.values()))
        self.dt_s = plant.params.dt_s
        self.lead_s = departure_lead_s(plant.params)
        self.leg = -1
        self.trip: PlantTrip | None = None
        self.departed_s = 0.0          # service time of the running leg's t = 0
        self.steps = 0                 # steps since the first lead (the /clock)
        self.outcome, self.finished = "waiting", False
        self.events: list[tuple[str, str, dict[str, Any]]] = []
        self.stations: list[dict[str, Any]] = []    # one per leg: its run and its arrival
        self._next_departure_s: float | None = None
        self._arrival_s = 0.0
        self._waiting = False
        self._awaited: tuple[int, float] | None = None   # (leg, departure) a re-plan is due for

    # -- PlantTrip's interface (plant node, pacing) ---------------------------------------------
    @property
    def plant(self) -> TrainPlant:
        return self.trip.plant

    @property
    def k(self) -> int:
        return self.trip.k

    @property
    def lead_steps(self) -> int:
        return self.trip.lead_steps

    @property
    def emergency(self) -> int:
        return self.trip.emergency

    @property
    def silent(self) -> bool:
        return self.trip.silent

    @property
    def fresh_step(self) -> int:
        return self.trip.fresh_step

    @property
    def max_overrun_s(self) -> float:
        return self.trip.max_overrun_s

    @property
    def service_time_s(self) -> float:
        return self.departed_s + self.trip.k * self.dt_s

    def command_arrived(self, a_cmd_mps2: float, command_step: int) -> None:
        self.trip.command_arrived(a_cmd_mps2, command_step)

    def offer(self, command_step: int) -> int:
        return self.trip.offer(command_step)

    def controller_silent(self, timeout_s: float) -> None:
        self.trip.controller_silent(timeout_s)

    def step_with(self, a_cmd_mps2: float, command_step: int) -> TrainState:
        self.trip.command_arrived(a_cmd_mps2, command_step)
        return self._after(self.trip.step_held(a_cmd_mps2))

    def step_held(self, a_cmd_mps2: float) -> TrainState:
        return self._after(self.trip.step_held(a_cmd_mps2))

    def step_without(self) -> TrainState:
        return self._after(self.trip.step_without())

    def take_events(self) -> list[tuple[str, str, dict[str, Any]]]:
        for kind, message in self.trip.take_events():
            self.events.append((kind, message, {}))
        events, self.events = self.events, []
        return events

    # -- the service ----------------------------------------------------------------------------
    def awaiting_replan(self) -> bool:
        """The next step would close the doors for a moved departure whose re-plan is not in
        (see the module docstring)."""
        if self._awaited is None or self._next_departure_s is None:
            return False
        leg, departure = self._awaited
        info = self.section_of(leg)
        if info is not None and abs(info[0] - departure) <= 1e-3:
            self._awaited = None   # the re-planned section is in
            return False
        return (self.service_time_s + 2 * self.dt_s
                >= self._next_departure_s - self.lead_s - 1e-9)

    def give_up_replan(self, why: str) -> None:
        """Depart on the section there is: the awaited re-plan failed or took too long."""
        if self._awaited is None:
            return
        leg = self._awaited[0]
        self._awaited = None
        self._event("replan-missed", f"leg {leg}: {why}: departing on the section planned "
                    "for another departure", leg=leg)

    def start(self) -> bool:
        """Start the first leg's lead once it has a section (False: not yet)."""
        info = self.section_of(0)
        if info is None:
            return False
        self._depart(0, info, max(info[0], self.schedule.legs[0].departure_s))
        return True

    def retime(self, end_time_s: float) -> None:
        """The running leg's reference now ends at `end_time_s` (its time): a new section."""
        trip = self.trip
        trip.end_time_s = end_time_s
        trip.max_steps = (int(math.ceil((end_time_s + trip.max_overrun_s) / self.dt_s)) + 1
                          + trip.lead_steps)

    def _depart(self, leg: int, info: SectionInfo, departure_s: float) -> None:
        sl = self.schedule.legs[leg]
        old = self.trip
        self.trip = PlantTrip(self.plants[sl.direction], *self._trip_args)
        if old is not None:   # the silent flag and the fresh step carry over to the new leg
            self.trip.silent = old.silent
        self.trip.depart(sl.start_m, 0.0, info[1], self.lead_s)
        self.leg, self.departed_s = leg, departure_s
        self._next_departure_s, self._waiting, self._awaited = None, False, None
        self.outcome = "running"
        self._event("doors-closed", f"doors closed at {sl.from_stop}: departure in "
                    f"{self.lead_s:.2f} s", leg=leg, stop=sl.from_stop,
                    departure_s=departure_s)

    def _after(self, state: TrainState) -> TrainState:
        self.steps += 1
        trip = self.trip
        if trip.k == 0:
            sl = self.schedule.legs[self.leg]
            deviation = self.departed_s - sl.departure_s
            self._event("departure", f"left {sl.from_stop} {deviation:+.2f} s against the "
                        "timetable", leg=self.leg, stop=sl.from_stop,
                        deviation_s=deviation, timetable_s=sl.departure_s,
                        time_s=self.departed_s)
        if trip.outcome == OVERRUN:
            self.outcome, self.finished = OVERRUN, True
            return state
        if trip.outcome != ARRIVED:
            return state
        if self._next_departure_s is None and not self._waiting:
            self._arrived(state)
            if self.finished:
                return state
        if self._next_departure_s is None:   # waiting for the next section
            info = self.section_of(self.leg + 1)
            if info is None:
                return state
            self._schedule_departure(info)
        if self.service_time_s + self.dt_s >= self._next_departure_s - self.lead_s - 1e-9:
            self._depart(self.leg + 1, self.section_of(self.leg + 1), self._next_departure_s)
        return state

    def _arrived(self, state: TrainState) -> None:
        trip, sl = self.trip, self.schedule.legs[self.leg]
        arrival = self.departed_s + (trip.k - trip.still) * self.dt_s
        self._arrival_s = arrival
        error = state[1] - sl.end_m
        self.stations.append({"leg": self.leg, "journey": sl.journey, "from_stop": sl.from_stop,
                              "to_stop": sl.to_stop, "departure_s": self.departed_s,
                              "timetable_departure_s": sl.departure_s, "arrival_s": arrival,
                              "timetable_arrival_s": sl.arrival_s, "stop_error_m": error})
        self._event("arrival", f"stopped at {sl.to_stop} {arrival - sl.arrival_s:+.2f} s "
                    f"against the timetable, {error:+.3f} m off the stop", leg=self.leg,
                    stop=sl.to_stop, deviation_s=arrival - sl.arrival_s,
                    timetable_s=sl.arrival_s, time_s=arrival, stop_error_m=error)
        self._event("doors-open", f"doors open at {sl.to_stop}", leg=self.leg,
                    stop=sl.to_stop)
        if self.leg + 1 >= len(self.schedule.legs):
            self.outcome, self.finished = ARRIVED, True
            return
        info = self.section_of(self.leg + 1)
        if info is None:
            self._waiting = True
            self._event("waiting-for-section", f"no section yet for leg {self.leg + 1}: "
                        "holding at the station", leg=self.leg + 1)
            return
        self._schedule_departure(info)

    def _schedule_departure(self, info: SectionInfo) -> None:
        nxt = self.schedule.legs[self.leg + 1]
        departure = max(nxt.departure_s, info[0], self._arrival_s + nxt.min_dwell_s)
        extension = self.extensions.get(nxt.index, 0.0)
        self._next_departure_s = max(departure + extension,
                                     self.service_time_s + self.lead_s + self.dt_s)
        if extension > 0.0:
            self._event("dwell-extended", f"dwell at {nxt.from_stop} extended by "
                        f"{extension:g} s", leg=nxt.index, stop=nxt.from_stop,
                        extension_s=extension, departure_s=self._next_departure_s)
        moved = self._next_departure_s - info[0]
        if abs(moved) > self.replan_threshold_s:   # known now: the planner can re-plan
            self._event("departure-moved", f"departure from {nxt.from_stop} {moved:+.2f} s "
                        "off the plan", leg=nxt.index, stop=nxt.from_stop,
                        departure_s=self._next_departure_s, planned_s=info[0])
            if self.awaits_replans:
                self._awaited = (nxt.index, self._next_departure_s)

    def _event(self, kind: str, message: str, **fields: Any) -> None:
        self.events.append((kind, message, fields))
