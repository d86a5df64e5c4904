"""The service's plans: each journey planned once, its sections, re-plans from a train state.

`ServicePlanner` holds the plan of each direction (`journey.planner.plan_journey`) and the
schedule, and answers, per leg of the service, the section to run: the profile in the leg's
own time (t = 0 at its departure, positions along the direction's line), the planned
departure in service time and the planned energy. A re-plan (`replan`, of a `ReplanRequest`) calls
`journey.replan.replan` on the journey's original plan from a train state, in journey time:
at a stop (a late or early departure) or mid-section (off its plan); the legs after get their
new allocated times, planned on the journey's curves (a curve point that runs that long is
reused). Each re-plan raises the revision. Pure core: no clocks but the CPU-time figure.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from metro_ato.errors import ParameterError
from metro_ato.journey.legs import leg_problem
from metro_ato.journey.model import Journey
from metro_ato.journey.planner import leg_point, plan_journey
from metro_ato.journey.settings import CurveSettings
from metro_ato.journey.timetable import plain_journey
from metro_ato.model.line import Line
from metro_ato.planning import PlanningProblem
from metro_ato.journey.replan import TrainState, replan
from metro_ato.journey.result import JourneyPlan
from metro_ato.profile import SpeedProfile
from metro_ato.service.schedule import ServiceSchedule, service_schedule

REPLAN_SALT = 40
SERVICE_SETTINGS = CurveSettings(split_passing=False, certify=False)


@dataclass(frozen=True, eq=False)
class Section:
    """What leg `leg` of the service runs: `profile` in the leg's time (t = 0 at its
    departure), planned to depart at `departure_s` (service time), `energy_j` planned,
    from plan revision `revision`."""

    leg: int
    revision: int
    departure_s: float
    profile: SpeedProfile
    energy_j: float

    @property
    def running_time_s(self) -> float:
        return float(self.profile.t_s[-1])


@dataclass(frozen=True)
class ReplanRecord:
    """A re-plan: why, from which state (service time), what it changed, its CPU time."""

    revision: int
    leg: int
    reason: str
    time_s: float
    position_m: float
    speed_mps: float
    at_stop: bool
    cpu_s: float
    terminus_arrival_s: float      # the journey's end, as re-planned (service time)
    missed_s: float                # total window violation left


def _local(profile: SpeedProfile, t0_s: float, s0_m: float) -> SpeedProfile:
    """`profile` with t shifted by -t0 and s by +s0."""
    return SpeedProfile.from_arrays({"t_s": profile.t_s - t0_s, "s_m": profile.s_m + s0_m,
                                     "v_mps": profile.v_mps, "a_mps2": profile.a_mps2,
                                     "mode": profile.mode}, source="service")


MAX_OFF_PLAN_REPLANS = 3   # per leg: a train that stays off its plan keeps its recovery


@dataclass(frozen=True)
class ReplanRequest:
    """A re-plan of service leg `leg` from the train at (time_s [service], position_m,
    speed_mps), and why; `departed_s`: the service time the leg left its stop (mid-section: its
    profile's time counts from there), None at a stop (it departs at `time_s`)."""

    leg: int
    reason: str
    time_s: float
    position_m: float
    speed_mps: float
    departed_s: float | None = None


def moved_departure_replan(schedule: ServiceSchedule, event: dict) -> ReplanRequest:
    """The re-plan a `departure-moved` event asks for: its leg's journey from the stop, at
    standstill, at the moved departure (service time)."""
    leg = int(event["leg"])
    departure = float(event.get("departure_s", 0.0))
    late = departure > float(event.get("planned_s", departure))
    return ReplanRequest(leg, "late departure" if late else "early departure", departure,
                         schedule.legs[leg].start_m, 0.0)


class ServicePlanner:
    """The sections of a service and its re-plans; see the module docstring."""

    def __init__(self, plans: dict[str, JourneyPlan], schedule: ServiceSchedule) -> None:
        self.plans = plans
        self.schedule = schedule
        self.revision = 0
        self.replans: list[ReplanRecord] = []
        self.off_plan_replans: dict[int, int] = {}   # per leg
        self._sections: dict[int, Section] = {}
        for leg in schedule.legs:
            lp = plans[leg.direction].legs[leg.leg]
            self._sections[leg.index] = Section(
                leg.index, 0, leg.departure_s, _local(lp.profile, float(lp.profile.t_s[0]),
                                                      lp.start_m), lp.energy_j)

    def section(self, leg: int) -> Section:
        """The section leg `leg` runs as planned now."""
        return self._sections[leg]

    def timetable_section(self, leg: int) -> Section:
        """The section as first planned (revision 0)."""
        sl = self.schedule.legs[leg]
        lp = self.plans[sl.direction].legs[sl.leg]
        return Section(leg, 0, sl.departure_s, _local(lp.profile, float(lp.profile.t_s[0]),
                                                      lp.start_m), lp.energy_j)

    def off_plan_replan(self, leg: int, departed_s: float, t_s: float, position_m: float,
                        speed_mps: float) -> ReplanRequest | None:
        """The re-plan of leg `leg` (departed at service time `departed_s`) for a train found
        off its plan `t_s` after that departure at (position_m, speed_mps); None at or before
        the departure and after MAX_OFF_PLAN_REPLANS of that leg (it keeps its recovery)."""
        if t_s <= 0.0 or self.off_plan_replans.get(leg, 0) >= MAX_OFF_PLAN_REPLANS:
            return None
        self.off_plan_replans[leg] = self.off_plan_replans.get(leg, 0) + 1
        return ReplanRequest(leg, "off plan", departed_s + t_s, position_m,
                             max(speed_mps, 0.0), departed_s)

    def replan(self, request: ReplanRequest) -> list[Section]:
        """Re-plan the journey of the request's leg from its train state; the new sections of
        that leg and the legs after it in its journey."""
        q = request
        start = time.process_time()
        sl = self.schedule.legs[q.leg]
        plan = self.plans[sl.direction]
        offset = self.schedule.journey_offsets_s[sl.journey]
        r = replan(plan, TrainState(q.time_s - offset, q.position_m, q.speed_mps))
        first = sl.index - sl.leg + r.leg     # the service leg the re-plan starts on
        self.revision += 1
        out = []
        t0 = float(r.profile.t_s[0]) if q.departed_s is None else q.departed_s - offset
        out.append(Section(first, self.revision, t0 + offset,
                           _local(r.profile, t0, 0.0), r.energy_j))
        for k in range(1, len(r.allocation.running_time_s)):
            i = r.leg + k
            lp = plan.legs[i]
            time_k = float(r.allocation.running_time_s[k])
            if abs(time_k - lp.allocated_time_s) <= 1e-6:
                point = lp.point
            else:
                problem = leg_problem(plan.template, plan.journey, lp.leg)
                point = leg_point(problem, plan.curves[i], time_k, plan.settings, i,
                                  REPLAN_SALT + self.revision)
            profile = point.plan.profile
            out.append(Section(first + k, self.revision,
                               float(r.allocation.departure_s[k]) + offset,
                               _local(profile, float(profile.t_s[0]), lp.start_m),
                               point.energy_j))
        for section in out:
            self._sections[section.leg] = section
        self.replans.append(ReplanRecord(
            self.revision, first, q.reason, q.time_s, q.position_m, q.speed_mps, r.at_stop,
            time.process_time() - start, float(r.allocation.arrival_s[-1]) + offset,
            float(sum(m.by_s for m in r.misses))))
        return out

    def planned_energy_j(self) -> float:
        """Planned traction energy of the whole service (revision 0)."""
        return float(np.sum([self.timetable_section(leg.index).energy_j
                             for leg in self.schedule.legs]))


def service_journeys(track: Line, template: PlanningProblem, from_stop: int, to_stop: int,
                     dwell_s: float, supplement: float, round_trip: bool,
                     journey: Journey | None = None) -> dict[str, Journey]:
    """{direction: journey}: stops from_stop..to_stop of `track` (to_stop -1: the last) up,
    and back down with `round_trip`; or the given `journey` (up only)."""
    if journey is not None:
        if round_trip:
            raise ParameterError("round_trip", True, "false with a journey file (its timing "
                                 "points run one way)")
        return {journey.direction: journey}
    last = len(track.stations) - 1 if to_stop < 0 else to_stop
    out = {"up": plain_journey(track, template, from_stop, last, "up", dwell_s,
                               supplement=supplement)}
    if round_trip:
        out["down"] = plain_journey(track, template, last, from_stop, "down", dwell_s,
                                    supplement=supplement)
    return out


def plan_service(journeys: dict[str, Journey], template: PlanningProblem, trips: int = 1,
                 round_trip: bool = False, layover_s: float = 120.0,
                 settings: CurveSettings = SERVICE_SETTINGS) -> ServicePlanner:
    """Plan every journey of the service once and lay them out (`service_schedule`)."""
    plans = {d: plan_journey(j, template, settings=settings) for d, j in journeys.items()}
    return ServicePlanner(plans, service_schedule(plans, trips, round_trip, layover_s))
