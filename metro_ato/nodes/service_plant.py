"""The plant node's line service: the timetable and the sections it runs, a plant per
direction, and the `LineTrip` over them (service/line_trip.py).

`plan/journey` gives the schedule, `plan/sections` the legs' sections (the latest revision
wins); a re-plan of the running leg moves its reference end (`LineTrip.retime`), and a
departure that awaits its re-plan goes on once the section is in or `plan/status` reports the
re-plan failed (`Pacer.resume`).
"""
from __future__ import annotations

from typing import Any, Callable

from metro_ato.nodes.messages import json_from_msg
from metro_ato.nodes.qos import subscription
from metro_ato.nodes.service_inbox import SectionInbox, schedule_from_rows
from metro_ato.plant.train_plant import PlantParams, TrainPlant
from metro_ato.service.closed_loop import section_end_s
from metro_ato.service.extensions import parse_extensions, random_extensions
from metro_ato.service.line_trip import LineTrip


class ServicePlant:
    """The service side of the plant node (`node`); `on_input()` runs when an input came."""

    def __init__(self, node, settings: dict[str, Any], params: PlantParams,
                 on_input: Callable[[], None]) -> None:
        self.node, self.settings, self.params = node, settings, params
        self._on_input = on_input
        self.extensions = parse_extensions(settings["dwell_extensions"])
        self.schedule = None
        self.plants: dict[str, TrainPlant] = {}
        self._ends: dict[tuple[int, int], float] = {}
        self.inbox = SectionInbox(node, self._on_sections, node.guard, node.run_id,
                                  on_journey=self._on_journey)
        self._status = subscription(node, "plan/status", self._on_plan_status)

    def _running(self) -> LineTrip | None:
        trip = self.node.trips.trip
        return trip if isinstance(trip, LineTrip) and not trip.finished else None

    def set_train(self, plant: TrainPlant, rng) -> None:
        """The train on the served line (`plant`, drawing from `rng`); the down direction
        runs its reversal on the same random stream."""
        self.plants = {"up": plant, "down": TrainPlant(plant.vehicle, plant.line.reversed(),
                                                       self.params, rng=rng)}
        if self.inbox.journey is not None:
            self._on_journey(self.inbox.journey)

    def _on_journey(self, rows) -> None:
        if not self.plants or self._running() is not None:
            return
        self.schedule = schedule_from_rows(rows, {d: p.line for d, p in self.plants.items()})
        self._on_input()

    def _on_sections(self, legs: list[int]) -> None:
        trip = self._running()
        if trip is not None and trip.leg in legs:
            trip.retime(self.section_of(trip.leg)[1])   # a re-plan of the running leg
        if self.node.pacer is not None:
            self.node.pacer.resume()   # a departure that awaited this re-plan
        self._on_input()

    def _on_plan_status(self, msg) -> None:
        status = self.node.guard.decode(json_from_msg, "plan/status", msg, self.node.run_id)
        trip = self._running()
        if status is not None and status.get("state") == "replan-failed" and trip is not None:
            trip.give_up_replan(f"the re-plan failed ({status.get('message', '')})")
            self.node.pacer.resume()

    def section_of(self, leg: int):
        """(planned departure, reference end) of a leg's latest section, or None."""
        section = self.inbox.sections.get(leg)
        if section is None:
            return None
        key = (leg, section.revision)
        if key not in self._ends:
            self._ends[key] = section_end_s(section.profile, self.params.dt_s)
        return section.departure_s, self._ends[key]

    def blocker(self) -> tuple[str | None, None]:
        """(what the service's departure still waits for, None): the timetable and the first
        leg's section, or nothing (as `TripSequence.blocker`; a service refuses nothing)."""
        ready = self.schedule is not None and self.section_of(0) is not None
        return (None if ready else "the timetable and the first section"), None

    def start_trip(self, trip_args: tuple) -> LineTrip:
        """The service's LineTrip, departed: injected and seeded random dwell extensions;
        in lockstep with re-planning a moved departure awaits its re-plan."""
        s = self.settings
        extensions = random_extensions(len(self.schedule.legs), s["random_extension_share"],
                                       s["random_extension_max_s"], s["seed"])
        for leg, seconds in self.extensions.items():
            extensions[leg] = extensions.get(leg, 0.0) + seconds
        trip = LineTrip(self.plants, self.schedule, self.section_of, extensions, *trip_args,
                        replan_threshold_s=s["replan_threshold_s"],
                        awaits_replans=s["replanning"] and s["rate"] == 0)
        trip.start()
        return trip
