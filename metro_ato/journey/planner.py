"""Plan a whole journey: curves per leg, an allocation, and each leg planned at its time.

Legs (legs.py) are the journey's sections, split at passing points with a time window when
`CurveSettings.split_passing` holds and the planner accepts the speed there as an end and a
start speed: the journey is first planned unsplit (the window linearised inside its leg), then
split at the speed the unsplit plan has at the point (clamped to the point's bounds) and
planned again with the window as an exact boundary. After the allocation every leg is planned
at its allocated time (a curve point that runs exactly that long is reused: the optimal
allocation mostly lands on hull vertices, which are such points). With `adaptive_rounds` each
leg's curve is then sampled again between its allocated time and the hull vertices beside it
(the exact method: one DP sweep between those vertices' multipliers) and the allocation
recomputed; with `refine_rounds` the legs' new plans join the curves and the allocation is
recomputed where it moved. Each leg's plan is certified at its allocated time
(planning.bound). A leg that runs shorter than allocated arrives early and waits at its stop;
into a split passing point, where it cannot wait, it is planned again until it runs its time.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

import numpy as np

from metro_ato.errors import InfeasibleError, ParameterError
from metro_ato.journey.allocation import Boundary, allocate
from metro_ato.journey.curves import (CurvePoint, SectionCurve, plan_point, plan_points,
                                     section_curve)
from metro_ato.journey.legs import Leg, inner_points, journey_legs, leg_problem
from metro_ato.journey.model import Journey
from metro_ato.journey.result import JourneyPlan, LegPlan, passing_report, stitch
from metro_ato.journey.settings import (ADAPTIVE_MIN_SPAN_S, MIN_SUPPLEMENT, PASSING_SOLVES,
                                        REPLAN_TOL_S, CurveSettings)
from metro_ato.planning import PlanningProblem
from metro_ato.planning.bound import lower_bound


def check_reachable(journey: Journey, boundaries: Sequence[Boundary], legs: Sequence[Leg],
                    min_times_s: Sequence[float]) -> None:
    """Raise InfeasibleError naming the first window the fastest run cannot meet."""
    first = boundaries[0].departure
    t = first.earliest_s if first is not None and first.earliest_s is not None else 0.0
    for b, boundary in enumerate(boundaries[1:], start=1):
        t += min_times_s[b - 1]
        position = legs[b - 1].end_m
        checks = [("arrival at", boundary.arrival, t)]
        if b < len(legs) and boundary.is_stop:
            earliest = boundary.departure.earliest_s if boundary.departure else None
            t = max(t + boundary.min_dwell_s, earliest if earliest is not None else -math.inf)
            checks.append(("departure from", boundary.departure, t))
        for what, point, time_s in checks:
            if point is not None and point.latest_s is not None and \
                    time_s > point.latest_s + 1e-6:
                raise InfeasibleError(
                    f"journey {journey.name}: {what} {boundary.name} ({position:.0f} m) has "
                    f"latest time {point.latest_s:g} s, {time_s - point.latest_s:.2f} s earlier "
                    f"than the fastest run reaches it ({time_s:.2f} s)")


def journey_supplement(journey: Journey, min_times_s: Sequence[float]) -> float:
    """Running-time supplement the journey's end window leaves over the fastest run."""
    end = journey.stops[-1].arrival
    target = end.latest_s if end.latest_s is not None else end.earliest_s
    if target is None:
        return MIN_SUPPLEMENT
    start = journey.stops[0].departure.earliest_s or 0.0
    dwell = sum(s.min_dwell_s for s in journey.stops[1:-1])
    return max((target - start - dwell) / sum(min_times_s) - 1.0, 0.0)


def leg_curves(problems: Sequence[PlanningProblem], settings: CurveSettings,
               supplement: float) -> tuple[SectionCurve, ...]:
    """The curve of every leg at T_min (1 + f) for f in `settings.sample_fractions`."""
    minimum = [p.track.minimum_running_time_s for p in problems]
    fractions = settings.sample_fractions(supplement)
    return tuple(section_curve(problem, [m * (1.0 + f) for f in fractions], settings.method,
                               settings.rng(leg), **settings.options(curve=True))
                 for leg, (problem, m) in enumerate(zip(problems, minimum)))


def journey_curves(journey: Journey, template: PlanningProblem,
                   settings: CurveSettings = CurveSettings()) -> tuple[SectionCurve, ...]:
    """The curves of the journey's sections (unsplit legs), for reuse across allocations;
    raises first when the fastest run misses a window."""
    legs, boundaries = journey_legs(journey)
    problems = [leg_problem(template, journey, leg) for leg in legs]
    minimum = [p.track.minimum_running_time_s for p in problems]
    check_reachable(journey, boundaries, legs, minimum)
    return leg_curves(problems, settings, journey_supplement(journey, minimum))


def leg_point(problem: PlanningProblem, curve: SectionCurve, time_s: float,
              settings: CurveSettings, leg: int, salt: int = 0) -> CurvePoint:
    """The plan of a leg at `time_s`: a curve point that runs exactly that long, else a new
    plan at it."""
    for p in curve.points:
        if p.result is not None and abs(p.running_time_s - time_s) <= 1e-6:
            return p
    time_s = max(time_s, curve.min_time_s * (1.0 + 1e-6))
    return plan_point(problem, time_s, settings.method, settings.rng(leg, salt),
                      **settings.options())


def _around(curve: SectionCurve, time_s: float) -> list[float]:
    """Times halfway to the hull vertices on either side of `time_s`, where they are more
    than ADAPTIVE_MIN_SPAN_S away (the span of the adaptive samples of a round)."""
    t = curve.hull_time_s
    out = []
    below, above = t[t < time_s - 1e-6], t[t > time_s + 1e-6]
    if len(below) and time_s - below[-1] > ADAPTIVE_MIN_SPAN_S:
        out.append(0.5 * (time_s + below[-1]))
    if len(above) and above[0] - time_s > ADAPTIVE_MIN_SPAN_S:
        out.append(0.5 * (time_s + above[0]))
    return out


def certify(problem: PlanningProblem, point: CurvePoint, time_s: float) -> float:
    """Certified lower bound on the energy of every profile that meets `time_s`."""
    trip = max(time_s, point.running_time_s)
    seeds = [0.5 * point.plan.profile.v_mps ** 2]
    return lower_bound(problem.with_trip_time(trip), seeds=seeds).energy_j


def _plan_legs(journey, template, rule, settings, legs, boundaries, curves, split, notes,
               strict=True):
    problems = [leg_problem(template, journey, leg) for leg in legs]
    minimum = [p.track.minimum_running_time_s for p in problems]
    check_reachable(journey, boundaries, legs, minimum)
    curves = list(curves) if curves is not None else list(
        leg_curves(problems, settings, journey_supplement(journey, minimum)))
    first = boundaries[0].departure
    start = first.earliest_s if first is not None and first.earliest_s is not None else 0.0
    alloc = allocate(curves, boundaries, rule, start,
                     inner_points(journey, legs, curves, split))
    if alloc.misses and rule == "optimal" and strict:
        raise InfeasibleError(f"journey {journey.name}: the windows cannot all be met: "
                              + "; ".join(m.describe() for m in alloc.misses))
    points = [leg_point(problems[i], curves[i], t, settings, i)
              for i, t in enumerate(alloc.running_time_s)]
    rounds = settings.refine_rounds + settings.adaptive_rounds if rule == "optimal" else 0
    for r in range(rounds):
        extra = [[] if p in c.points else [p] for c, p in zip(curves, points)]
        if r < settings.adaptive_rounds:
            for i, t in enumerate(alloc.running_time_s):
                extra[i] += plan_points(problems[i], _around(curves[i], float(t)),
                                        settings.method, settings.rng(i, 50 + r), curves[i],
                                        **settings.options(curve=True))
        curves = [c.with_points(e) if e else c for c, e in zip(curves, extra)]
        again = allocate(curves, boundaries, rule, start,
                         inner_points(journey, legs, curves, split))
        moved = np.abs(again.running_time_s - alloc.running_time_s) > REPLAN_TOL_S
        if not np.any(moved):
            if r + 1 >= settings.adaptive_rounds:
                break
            continue
        alloc = again
        points = [leg_point(problems[i], curves[i], t, settings, i, r + 1) if moved[i]
                  else points[i] for i, t in enumerate(alloc.running_time_s)]
    alloc, points = _no_short_passing(problems, curves, boundaries, inner_points(
        journey, legs, curves, split), alloc, points, settings, start, rule)
    plans: list[LegPlan] = []
    for i, leg in enumerate(legs):
        departure = float(alloc.departure_s[i])
        if i and not boundaries[i].is_stop:   # no waiting at a passing point
            departure = plans[-1].arrival_s
        bound = (certify(problems[i], points[i], float(alloc.running_time_s[i]))
                 if settings.certify and settings.method == "optimal" else math.nan)
        plans.append(LegPlan(leg, curves[i].min_time_s, float(alloc.running_time_s[i]),
                             points[i], departure, bound))
    return JourneyPlan(journey, template, settings, tuple(curves), boundaries,
                       inner_points(journey, legs, curves, split), alloc, tuple(plans),
                       tuple(split), tuple(notes))


def _no_short_passing(problems, curves, boundaries, inner, alloc, points, settings, start,
                      rule):
    """A leg that ends at a split passing point cannot wait there: when its plan runs short of
    the allocation, it is planned again at a longer request until it runs at least the
    allocated time (PASSING_SOLVES tries), and the legs after it are re-allocated with the
    legs up to it fixed at their plans."""
    points = list(points)
    for i in range(len(points) - 1):
        if boundaries[i + 1].is_stop:
            continue
        target = float(alloc.running_time_s[i])
        request = target
        for k in range(PASSING_SOLVES):
            short = target - points[i].running_time_s
            if short <= REPLAN_TOL_S:
                break
            request += short + REPLAN_TOL_S
            points[i] = plan_point(problems[i], request, settings.method,
                                   settings.rng(i, 90 + k), **settings.options())
        fixed = [SectionCurve(p.running_time_s, (p,), "fixed") for p in points[:i + 1]]
        alloc = allocate(fixed + list(curves[i + 1:]), boundaries, rule, start, inner)
        points[i + 1:] = [leg_point(problems[j], curves[j], float(alloc.running_time_s[j]),
                                    settings, j, 95) for j in range(i + 1, len(points))]
    return alloc, points


def _split_speeds(plan: JourneyPlan) -> tuple[dict[int, float], list[str]]:
    """Speeds to split the journey at: each windowed passing point at the speed the plan has
    there, within the point's bounds, where the planner accepts it."""
    speeds, notes = {}, []
    for i, point in enumerate(plan.journey.passing_points):
        if not point.has_window:
            continue
        leg = plan.legs[plan.leg_of(point.position_m)]
        v = float(np.interp(point.position_m - leg.start_m, leg.profile.s_m, leg.profile.v_mps))
        v = max(v, point.min_speed_mps or 0.0)
        v = min(v, point.max_speed_mps if point.max_speed_mps is not None else v)
        try:
            leg_problem(plan.template, plan.journey, replace(leg.leg, end_m=point.position_m,
                                                             end_speed_mps=v))
        except ParameterError as exc:
            notes.append(f"passing point {point.position_m:.0f} m not split (its window is "
                         f"linearised inside the leg): the planner refuses {v:.2f} m/s as an "
                         f"end speed ({exc.allowed})")
            continue
        speeds[i] = v
    return speeds, notes


def plan_journey(journey: Journey, template: PlanningProblem, rule: str = "optimal",
                 settings: CurveSettings = CurveSettings(),
                 curves: Sequence[SectionCurve] | None = None) -> JourneyPlan:
    """Plan `journey` with `template`'s train and settings under allocation `rule`
    (optimal, proportional, uniform); `curves` (per section) reuses curves computed before."""
    legs, boundaries = journey_legs(journey)
    may_split = settings.split_passing and any(p.has_window for p in journey.passing_points)
    plan = _plan_legs(journey, template, rule, settings, legs, boundaries, curves, (), (),
                      strict=not may_split)
    if not may_split:
        return plan
    speeds, notes = _split_speeds(plan)
    if not speeds:
        if plan.allocation.misses and rule == "optimal":
            raise InfeasibleError(f"journey {journey.name}: the windows cannot all be met: "
                                  + "; ".join(m.describe() for m in plan.allocation.misses)
                                  + "; " + "; ".join(notes))
        return replace(plan, notes=tuple(notes))
    legs, boundaries = journey_legs(journey, speeds)
    known = {leg.leg: curve for leg, curve in zip(plan.legs, plan.curves)}
    new = [leg for leg in legs if leg not in known]
    supplement = journey_supplement(journey, [c.min_time_s for c in plan.curves])
    fresh = dict(zip(new, leg_curves([leg_problem(template, journey, leg) for leg in new],
                                     settings, supplement)))
    split_curves = [known[leg] if leg in known else fresh[leg] for leg in legs]
    return _plan_legs(journey, template, rule, settings, legs, boundaries, split_curves,
                      tuple(speeds), notes)


__all__ = ["CurveSettings", "JourneyPlan", "LegPlan", "certify", "journey_curves",
           "leg_point", "passing_report", "plan_journey", "stitch"]
