"""The legs of a journey: the runs the planner solves in one piece, and what lies between.

Every section (stop to stop) is one leg, unless it is split at passing points: a split point
ends one leg at a speed v_p and starts the next at v_p, and its time window becomes a boundary
of the allocation (exact). A passing window that is not split is an `InnerPoint` of its leg:
its passing time is linearised over the leg's planned profiles, t_p = departure + offset + rate
T (least squares over the curve's plans; an approximation, checked after planning).
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Mapping, Sequence

import numpy as np

from metro_ato.errors import InfeasibleError
from metro_ato.journey.allocation import Boundary, InnerPoint
from metro_ato.journey.curves import CurvePoint, SectionCurve
from metro_ato.journey.model import Journey
from metro_ato.journey.timetable import section_problem
from metro_ato.planning import PlanningProblem
from metro_ato.planning.problem import section_limits


@dataclass(frozen=True)
class Leg:
    """A run from `start_m` to `end_m` along the journey's line (section `section`)."""

    section: int
    start_m: float
    end_m: float
    from_name: str
    to_name: str
    start_speed_mps: float = 0.0
    end_speed_mps: float = 0.0

    @property
    def length_m(self) -> float:
        return self.end_m - self.start_m


def passing_name(position_m: float) -> str:
    """The name of a timed passing point at `position_m`."""
    return f"passing point {position_m:.0f} m"


def journey_legs(journey: Journey, split_speeds: Mapping[int, float] | None = None
                 ) -> tuple[tuple[Leg, ...], tuple[Boundary, ...]]:
    """Legs and boundaries; `split_speeds` maps passing-point indices (into
    journey.passing_points) to the speed the journey is split at there."""
    split_speeds = split_speeds or {}
    legs, boundaries = [], []
    for k, stop in enumerate(journey.stops):
        inner_stop = 0 < k < journey.n_sections
        boundaries.append(Boundary(stop.name, stop.arrival, stop.departure,
                                   stop.min_dwell_s if inner_stop else 0.0, True))
        if k == journey.n_sections:
            break
        start, name, speed = stop.position_m, stop.name, 0.0
        for i, point in enumerate(journey.passing_points):
            if i not in split_speeds or not (start < point.position_m
                                             < journey.stops[k + 1].position_m):
                continue
            v = split_speeds[i]
            legs.append(Leg(k, start, point.position_m, name, passing_name(point.position_m),
                            speed, v))
            boundaries.append(Boundary(passing_name(point.position_m), point, None, 0.0,
                                       False))
            start, name, speed = point.position_m, passing_name(point.position_m), v
        nxt = journey.stops[k + 1]
        legs.append(Leg(k, start, nxt.position_m, name, nxt.name, speed, 0.0))
    return tuple(legs), tuple(boundaries)


_PROBLEMS: OrderedDict = OrderedDict()   # (template, journey line, leg) -> the leg's problem
_PROBLEMS_LOCK = threading.Lock()         # re-plans run in worker threads
PROBLEMS_KEPT = 64


def leg_problem(template: PlanningProblem, journey: Journey, leg: Leg,
                trip_time_s: float = 1.0) -> PlanningProblem:
    """The planning problem of `leg` (raises ParameterError when the planner refuses its
    start or end speed). The problems of the PROBLEMS_KEPT legs asked for last are kept, so
    that a leg's Track is built once for its curve, its plans and its re-plans (keyed by the
    template and the journey's line themselves, which the entry holds)."""
    key = (id(template), id(journey.line), leg)
    with _PROBLEMS_LOCK:
        kept = _PROBLEMS.get(key)
        if kept is not None and kept[0] is template and kept[1] is journey.line:
            _PROBLEMS.move_to_end(key)
            problem = kept[2]
            if problem.trip_time_s == trip_time_s:
                return problem
            if "track" in problem.__dict__:   # built (cached_property): share it
                return problem.with_trip_time(trip_time_s)
            return replace(problem, trip_time_s=trip_time_s)
    line = journey.line.between(leg.start_m, leg.end_m, leg.from_name, leg.to_name)
    problem = section_problem(template, line, trip_time_s, start_speed_mps=leg.start_speed_mps,
                              end_speed_mps=leg.end_speed_mps)
    with _PROBLEMS_LOCK:
        _PROBLEMS[key] = (template, journey.line, problem)
        if len(_PROBLEMS) > PROBLEMS_KEPT:
            _PROBLEMS.popitem(last=False)
    return problem


def forget_kept() -> None:
    """Forget the kept leg problems and the sections' safety limits (a cold start)."""
    with _PROBLEMS_LOCK:
        _PROBLEMS.clear()
    section_limits.cache_clear()


def passing_time_s(point: CurvePoint, position_m: float) -> float:
    """Time from the leg's start to `position_m` (metres into the leg) on the point's plan."""
    p = point.plan.profile
    return float(np.interp(position_m, p.s_m, p.t_s - p.t_s[0]))


def inner_points(journey: Journey, legs: Sequence[Leg], curves: Sequence[SectionCurve],
                 split: Sequence[int] = ()) -> tuple[InnerPoint, ...]:
    """Windows of the passing points inside `legs` that are not split (indices in `split`)."""
    out = []
    for i, point in enumerate(journey.passing_points):
        if i in split or not point.has_window:
            continue
        for index, (leg, curve) in enumerate(zip(legs, curves)):
            if not leg.start_m < point.position_m < leg.end_m:
                continue
            planned = [p for p in curve.points if p.result is not None]
            if not planned:
                raise InfeasibleError(f"{passing_name(point.position_m)}: its leg has no "
                                      "planned profile to time it")
            t = np.array([p.running_time_s for p in planned])
            tp = np.array([passing_time_s(p, point.position_m - leg.start_m) for p in planned])
            if len(planned) >= 2 and np.ptp(t) > 1e-6:
                rate, offset = np.polyfit(t, tp, 1)
            else:
                rate, offset = tp[0] / t[0], 0.0
            out.append(InnerPoint(passing_name(point.position_m), index, point, float(offset),
                                  float(rate)))
    return tuple(out)
