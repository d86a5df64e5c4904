"""The timetable of a service: its journeys end to end, every leg with its stops and times.

A service is one journey, or with `round_trip` `trips` round trips: the up journey,
a layover of `layover_s` at its terminus, the down journey back (`Line.reversed()`), another
layover, and so on; a train that arrives late at a terminus turns round in half the layover
at least (TURNAROUND_SHARE). Service time runs from the first departure (0). Legs are numbered over
the whole service; leg `i` of journey `j` runs between the journey's stops i and i + 1 in
positions along that journey's line (the track, or the reversed track down).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from metro_ato.errors import ParameterError, require
from metro_ato.journey.result import JourneyPlan

MAX_TRIPS = 50
TURNAROUND_SHARE = 0.5   # a late train turns round in this share of the layover at least


@dataclass(frozen=True)
class ServiceLeg:
    """One leg of the service: journey `journey` (0, 1, ...), its leg `leg`, in `direction`,
    from stop `from_stop` to `to_stop` (names), [start_m, end_m] along that direction's line;
    `departure_s` and `arrival_s` the timetable in service time; `min_dwell_s` the least
    dwell at its first stop (0 at the service's first departure)."""

    index: int
    journey: int
    leg: int
    direction: str
    from_stop: str
    to_stop: str
    start_m: float
    end_m: float
    departure_s: float
    arrival_s: float
    min_dwell_s: float


@dataclass(frozen=True)
class ServiceSchedule:
    """The service's legs in order and each journey's offset (service time of its time 0)."""

    legs: tuple[ServiceLeg, ...]
    journey_offsets_s: tuple[float, ...]
    directions: tuple[str, ...]        # per journey

    @property
    def journeys(self) -> int:
        return len(self.journey_offsets_s)

    def legs_of(self, journey: int) -> tuple[ServiceLeg, ...]:
        return tuple(leg for leg in self.legs if leg.journey == journey)

    def first_leg(self, journey: int) -> int:
        return next(leg.index for leg in self.legs if leg.journey == journey)


def check_plan_for_service(plan: JourneyPlan) -> None:
    """A service stops at the end of every leg: a journey split at a passing point is not one."""
    for i, boundary in enumerate(plan.boundaries[1:-1], start=1):
        if not boundary.is_stop:
            raise ParameterError("journey", plan.journey.name, "a journey whose legs all end "
                                 f"at stops (leg {i - 1} ends at {boundary.name}: plan it with "
                                 "CurveSettings(split_passing=False))")


def service_schedule(plans: dict[str, JourneyPlan], trips: int = 1, round_trip: bool = False,
                     layover_s: float = 120.0) -> ServiceSchedule:
    """The schedule of `trips` journeys (or round trips) from the plans {direction: plan}."""
    require(isinstance(trips, int) and 1 <= trips <= MAX_TRIPS, "trips", trips,
            f"a number of trips in [1, {MAX_TRIPS}]", "service_schedule")
    require(math.isfinite(layover_s) and 0.0 <= layover_s <= 3600.0, "layover_s", layover_s,
            "a layover in [0, 3600] s", "service_schedule")
    require(round_trip or trips == 1, "trips", trips, "1 without round_trip (the train ends "
            "at the terminus: repeated journeys are round trips)", "service_schedule")
    directions: Sequence[str] = (["up", "down"] * trips if round_trip
                                 else [next(iter(plans))] * trips)
    for d in set(directions):
        require(d in plans, "plans", sorted(plans), f"a plan of the {d} journey",
                "service_schedule")
        check_plan_for_service(plans[d])
    legs: list[ServiceLeg] = []
    offsets: list[float] = []
    start = 0.0
    for j, direction in enumerate(directions):
        plan = plans[direction]
        stops = plan.journey.stops
        origin = plan.legs[0].departure_s
        offset = start - origin
        offsets.append(offset)
        for i, lp in enumerate(plan.legs):
            dwell = stops[i].min_dwell_s if i else (TURNAROUND_SHARE * layover_s if j else 0.0)
            legs.append(ServiceLeg(len(legs), j, i, direction, lp.from_stop, lp.to_stop,
                                   lp.start_m, lp.leg.end_m, lp.departure_s + offset,
                                   float(plan.allocation.arrival_s[i + 1]) + offset, dwell))
        start = legs[-1].arrival_s + layover_s
    return ServiceSchedule(tuple(legs), tuple(offsets), tuple(directions))
