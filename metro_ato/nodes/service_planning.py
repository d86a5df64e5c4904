"""The planner node's line service: plan the journeys, publish the timetable and the
sections, re-plan on the train's events, all in the node's worker thread.

At start (line and train in): the journeys (`service.planner.service_journeys`) are planned
once (`plan_service`); `plan/journey` gets the whole service's timetable, `plan/sections` the
sections of the first two journeys (revision 0), and the next journey's when a journey
departs. A `departure-moved` event (the plant's, at the start of a dwell whose departure is
more than `replan_threshold_s` off its section's plan) re-plans the journey from the stop at
that departure; a
controller's `reference-recovered` (the train off its plan after a watchdog or ATP brake or a
stale episode, or a re-planned section that came in when the train had left it behind)
re-plans from the measured state (`ServicePlanner.off_plan_replan`); each re-plan
publishes the new sections of the legs left in the journey (one revision) and its latency on
`plan/status`. Requests that come while a re-plan runs wait; of those, the newest per kind is
kept.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable

from metro_ato.errors import MetroAtoError
from metro_ato.io.journey import load_journey
from metro_ato.nodes.messages import table_msg
from metro_ato.nodes.service_inbox import journey_rows, sections_msg
from metro_ato.planning import PlanningProblem
from metro_ato.service.planner import (ReplanRequest, ServicePlanner, moved_departure_replan,
                                      plan_service, service_journeys)


class ServicePlanning:
    """The service side of the planner node (`node`); see the module docstring."""

    def __init__(self, node, publish_status: Callable[..., None]) -> None:
        self.node = node
        self._status = publish_status
        self.planner: ServicePlanner | None = None
        self.departed: dict[int, float] = {}     # leg -> service time of its departure
        self.published_journeys: set[int] = set()
        # (a journey to publish or a re-plan, the wall time it was asked), oldest first
        self._requests: list[tuple[int | ReplanRequest, float]] = []
        self._lock = threading.Lock()
        self.replan_latencies_s: list[float] = []
        self.failed_replans = 0

    # -- in the worker ----------------------------------------------------------------------
    def plan(self, vehicle, line, settings: dict[str, Any]) -> None:
        template = PlanningProblem(vehicle, line.interval(0, 1), 1.0,
                                   speed_limit=settings["speed_limit"],
                                   traction_share=settings["traction_share"],
                                   braking_share=settings["braking_share"],
                                   speed_margin_mps=settings["speed_margin_mps"])
        journey = (load_journey(settings["journey_file"], line, None,
                                settings["station_dwell_s"])
                   if settings["journey_file"] else None)
        journeys = service_journeys(line, template, settings["from_stop"], settings["to_stop"],
                                    settings["station_dwell_s"],
                                    settings["supplement_pct"] / 100.0, settings["round_trip"],
                                    journey)
        start = time.process_time()
        self.planner = plan_service(journeys, template, settings["trips"],
                                    settings["round_trip"], settings["layover_s"])
        schedule = self.planner.schedule
        self.node.journey_pub.publish(table_msg("plan/journey", journey_rows(schedule),
                                                self.node.run_id))
        for j in range(min(2, schedule.journeys)):
            self._publish_journey(j)
        end = schedule.legs[-1]
        self._status("ready", f"service of {schedule.journeys} journeys, {len(schedule.legs)} "
                     f"legs planned", service=True, legs=len(schedule.legs),
                     journeys=schedule.journeys, cpu_s=time.process_time() - start,
                     terminus_arrival_s=end.arrival_s,
                     energy_kJ=self.planner.planned_energy_j() / 1e3)

    def _publish_journey(self, journey: int) -> None:
        if journey in self.published_journeys or journey >= self.planner.schedule.journeys:
            return
        self.published_journeys.add(journey)
        legs = self.planner.schedule.legs_of(journey)
        self._publish([self.planner.section(leg.index) for leg in legs])

    def _publish(self, sections) -> None:
        directions = {leg.index: leg.direction for leg in self.planner.schedule.legs}
        self.node.sections_pub.publish(sections_msg(sections, directions, self.node.run_id))

    def work(self) -> None:
        """Serve the queued requests (in the worker)."""
        while True:
            with self._lock:
                if not self._requests:
                    return
                request, asked_s = self._requests.pop(0)
            if isinstance(request, ReplanRequest):
                self._replan(request, asked_s)
            else:
                self._publish_journey(request)

    def _replan(self, r: ReplanRequest, asked_s: float) -> None:
        self._status("replanning", f"leg {r.leg}: {r.reason}", leg=r.leg, reason=r.reason)
        try:
            sections = self.planner.replan(r)
        except MetroAtoError as exc:
            self.failed_replans += 1
            self._status("replan-failed", f"leg {r.leg}: {exc}", leg=r.leg, reason=r.reason)
            return
        except Exception as exc:  # noqa: BLE001 - the train keeps its recovery reference
            self.failed_replans += 1
            self._status("replan-failed", f"leg {r.leg}: internal error {exc!r}", leg=r.leg,
                         reason=r.reason)
            return
        self._publish(sections)
        latency = time.perf_counter() - asked_s
        self.replan_latencies_s.append(latency)
        rec = self.planner.replans[-1]
        self._status("replanned", f"leg {rec.leg}: {rec.reason}, revision {rec.revision}, "
                     f"terminus at {rec.terminus_arrival_s:.1f} s", revision=rec.revision,
                     leg=rec.leg, reason=rec.reason, latency_s=latency, cpu_s=rec.cpu_s,
                     terminus_arrival_s=rec.terminus_arrival_s, missed_s=rec.missed_s,
                     replans=len(self.planner.replans))

    # -- in the executor (events) ---------------------------------------------------------------
    def on_train_event(self, event: dict[str, Any], settings: dict[str, Any]) -> bool:
        """Queue what a train event asks for; True when the worker has work."""
        if self.planner is None:
            return False
        kind, leg = event.get("event"), event.get("leg")
        if not isinstance(leg, int) or not 0 <= leg < len(self.planner.schedule.legs):
            return False
        if kind == "departure":
            self.departed[leg] = float(event.get("time_s", 0.0))
            return False
        sl = self.planner.schedule.legs[leg]
        if (kind == "doors-closed" and sl.leg == 0
                and sl.journey + 1 < self.planner.schedule.journeys):
            return self._queue(sl.journey + 1)
        if kind != "departure-moved" or not settings["replanning"]:
            return False
        return self._queue(moved_departure_replan(self.planner.schedule, event))

    def on_control_event(self, event: dict[str, Any], settings: dict[str, Any]) -> bool:
        """A train the controller found off its plan: re-plan from its state."""
        if self.planner is None or not settings["replanning"]:
            return False
        leg = event.get("leg")
        if event.get("event") != "reference-recovered" or leg not in self.departed:
            return False
        t, s, v = event.get("t_s"), event.get("s_m"), event.get("v_mps")
        if not all(isinstance(x, (int, float)) for x in (t, s, v)):
            return False
        request = self.planner.off_plan_replan(leg, self.departed[leg], float(t), float(s),
                                               float(v))
        return request is not None and self._queue(request)

    def _queue(self, request: int | ReplanRequest) -> bool:
        """Queue a journey to publish or a re-plan; a newer re-plan of the same leg replaces a
        waiting one."""
        with self._lock:
            if isinstance(request, ReplanRequest):
                self._requests = [(r, t) for r, t in self._requests
                                  if not (isinstance(r, ReplanRequest) and r.leg == request.leg)]
            self._requests.append((request, time.perf_counter()))
        return True
