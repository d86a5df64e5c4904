"""Plan a whole journey: curves per leg, an allocation, and each leg re-planned at its time.

Legs are the journey's sections (stop to stop). A passing point with a time window inside a
leg is honoured through the allocation: its passing time is linearised over the leg's planned
profiles, t_p = departure + offset + rate T (split.py splits the leg at the point instead when
the planner accepts the speed there as a start and end speed). After the allocation every leg is
planned at its allocated time; with `refine_rounds`, the optimal allocation adds those plans
to the curves and is recomputed where it moved (the hull is then exact at the chosen times).
A leg whose plan runs shorter than allocated arrives early and waits: departures keep the
allocated times.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from metro_ato.errors import InfeasibleError, ParameterError
from metro_ato.journey.allocation import Allocation, Boundary, InnerPoint, allocate
from metro_ato.journey.curves import CurvePoint, SectionCurve, plan_point, section_curve
from metro_ato.journey.model import Journey, TimingPoint
from metro_ato.journey.timetable import section_problem
from metro_ato.planning import PlanningProblem
from metro_ato.planning.bound import lower_bound
from metro_ato.sim.modes import Mode

CURVE_SPREAD = (0.4, 0.8, 1.25, 2.0)   # curve samples at T_min (1 + spread x supplement)
MIN_SUPPLEMENT = 0.02     # the supplement the samples are spread over is at least this
REPLAN_TOL_S = 0.05       # a leg is re-planned when its allocated time moves more than this
PLAN_OPTIONS = {"certify": False, "max_levels": 400}   # certify: at the allocated time


@dataclass(frozen=True)
class CurveSettings:
    """How curves are sampled, legs planned and plans certified. `fractions` None: the
    samples spread over the journey's own supplement (CURVE_SPREAD)."""

    method: str = "optimal"
    fractions: tuple[float, ...] | None = None
    plan_options: dict[str, Any] = field(default_factory=lambda: dict(PLAN_OPTIONS))
    refine_rounds: int = 2
    certify: bool = True
    seed: int = 1

    def __post_init__(self) -> None:
        if self.fractions is not None and (
                not self.fractions or any(not (0.0 < f <= 3.0) for f in self.fractions)):
            raise ParameterError("fractions", self.fractions, "supplements in (0, 3]",
                                 "CurveSettings")
        if self.refine_rounds < 0:
            raise ParameterError("refine_rounds", self.refine_rounds, "an integer >= 0",
                                 "CurveSettings")

    def options(self) -> dict[str, Any]:
        return dict(self.plan_options) if self.method == "optimal" else {}

    def rng(self, leg: int, salt: int = 0) -> np.random.Generator | None:
        if self.method == "optimal":
            return None
        return np.random.default_rng([self.seed, leg, salt])

    def sample_fractions(self, supplement: float) -> tuple[float, ...]:
        if self.fractions is not None:
            return self.fractions
        return tuple(max(supplement, MIN_SUPPLEMENT) * f for f in CURVE_SPREAD)


@dataclass(frozen=True, eq=False)
class LegPlan:
    """One leg as planned: allocated time, the plan at it, and its times in the journey.
    `lower_bound_j` is certified for every profile that meets the allocated time."""

    from_stop: str
    to_stop: str
    start_m: float
    length_m: float
    min_time_s: float
    allocated_time_s: float
    point: CurvePoint
    departure_s: float
    lower_bound_j: float = math.nan

    @property
    def running_time_s(self) -> float:
        return self.point.running_time_s

    @property
    def arrival_s(self) -> float:
        return self.departure_s + self.running_time_s

    @property
    def energy_j(self) -> float:
        return self.point.energy_j

    @property
    def profile(self):
        return self.point.result.profile


@dataclass(frozen=True, eq=False)
class JourneyPlan:
    journey: Journey
    template: PlanningProblem
    settings: CurveSettings
    curves: tuple[SectionCurve, ...]
    boundaries: tuple[Boundary, ...]
    inner: tuple[InnerPoint, ...]
    allocation: Allocation
    legs: tuple[LegPlan, ...]

    @property
    def energy_j(self) -> float:
        return float(sum(leg.energy_j for leg in self.legs))

    @property
    def lower_bound_j(self) -> float:
        return float(sum(leg.lower_bound_j for leg in self.legs))

    @property
    def journey_time_s(self) -> float:
        return self.legs[-1].arrival_s - self.legs[0].departure_s

    def arrays(self) -> dict[str, np.ndarray]:
        """The whole journey's profile: t_s, s_m (along journey.line), v_mps, a_mps2, mode;
        a dwell is two samples at the stop in mode HOLD."""
        return stitch(self.legs)


def stitch(legs: Sequence[LegPlan]) -> dict[str, np.ndarray]:
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("t_s", "s_m", "v_mps", "a_mps2",
                                                           "mode")}
    for i, leg in enumerate(legs):
        p = leg.profile
        t = p.t_s - p.t_s[0] + leg.departure_s
        mode = p.mode.astype(np.int8).copy()
        if i + 1 < len(legs):
            mode[-1] = Mode.HOLD
        cut = slice(None)
        if parts["t_s"] and t[0] <= parts["t_s"][-1][-1] + 1e-9:   # no dwell: one sample
            cut = slice(1, None)
        parts["t_s"].append(t[cut])
        parts["s_m"].append(p.s_m[cut] + leg.start_m)
        parts["v_mps"].append(p.v_mps[cut])
        parts["a_mps2"].append(p.a_mps2[cut])
        parts["mode"].append(mode[cut])
    return {k: np.concatenate(v) for k, v in parts.items()}


def boundaries_of(journey: Journey) -> tuple[Boundary, ...]:
    out = []
    for b, stop in enumerate(journey.stops):
        inner_stop = 0 < b < journey.n_sections
        out.append(Boundary(stop.name, stop.arrival, stop.departure,
                            stop.min_dwell_s if inner_stop else 0.0, True))
    return tuple(out)


def passing_time_s(point: CurvePoint, position_m: float) -> float:
    """Time from the leg's start to `position_m` (metres into the leg) on the point's plan."""
    p = point.result.profile
    return float(np.interp(position_m, p.s_m, p.t_s - p.t_s[0]))


def inner_points(journey: Journey, curves: Sequence[SectionCurve],
                 first_leg: int = 0) -> tuple[InnerPoint, ...]:
    """Passing windows inside legs `first_leg`.., with t_p linear in T fitted over the leg's
    plans (leg indices counted from `first_leg`)."""
    out = []
    for leg in range(first_leg, journey.n_sections):
        start = journey.stops[leg].position_m
        curve = curves[leg - first_leg]
        for point in journey.passing_in(leg):
            if not point.has_window:
                continue
            planned = [p for p in curve.points if p.result is not None]
            if not planned:
                raise InfeasibleError(f"passing point at {point.position_m:.0f} m: its leg "
                                      "has no planned profile to time it")
            t = np.array([p.running_time_s for p in planned])
            tp = np.array([passing_time_s(p, point.position_m - start) for p in planned])
            if len(planned) >= 2 and np.ptp(t) > 1e-6:
                rate, offset = np.polyfit(t, tp, 1)
            else:
                rate, offset = tp[0] / t[0], 0.0
            out.append(InnerPoint(f"{point.position_m:.0f} m", leg - first_leg, point,
                                  float(offset), float(rate)))
    return tuple(out)


def check_reachable(journey: Journey, min_times_s: Sequence[float]) -> None:
    """Raise InfeasibleError naming the first window the fastest run cannot meet."""
    boundaries = boundaries_of(journey)
    t = boundaries[0].departure.earliest_s or 0.0
    for b, boundary in enumerate(boundaries[1:], start=1):
        t += min_times_s[b - 1]
        checks = [("arrival at", boundary.arrival, t)]
        if b < journey.n_sections:
            earliest = boundary.departure.earliest_s
            t = max(t + boundary.min_dwell_s, earliest if earliest is not None else -math.inf)
            checks.append(("departure from", boundary.departure, t))
        for what, point, time_s in checks:
            if point.latest_s is not None and time_s > point.latest_s + 1e-6:
                raise InfeasibleError(
                    f"journey {journey.name}: {what} {boundary.name} "
                    f"({journey.stops[b].position_m:.0f} m) has latest time "
                    f"{point.latest_s:g} s, {time_s - point.latest_s:.2f} s earlier than the "
                    f"fastest run reaches it ({time_s:.2f} s)")


def leg_problems(journey: Journey, template: PlanningProblem) -> list[PlanningProblem]:
    return [section_problem(template, line, 1.0) for line in journey.section_lines]


def journey_supplement(journey: Journey, min_times_s: Sequence[float]) -> float:
    """Running-time supplement the journey's end window leaves over the fastest run."""
    end = journey.stops[-1].arrival
    target = end.latest_s if end.latest_s is not None else end.earliest_s
    if target is None:
        return MIN_SUPPLEMENT
    start = journey.stops[0].departure.earliest_s or 0.0
    dwell = sum(s.min_dwell_s for s in journey.stops[1:-1])
    return max((target - start - dwell) / sum(min_times_s) - 1.0, 0.0)


def journey_curves(journey: Journey, template: PlanningProblem,
                   settings: CurveSettings = CurveSettings(),
                   problems: Sequence[PlanningProblem] | None = None
                   ) -> tuple[SectionCurve, ...]:
    """The curve of every leg at T_min (1 + f) for f in `settings.sample_fractions`."""
    problems = problems or leg_problems(journey, template)
    minimum = [p.track.minimum_running_time_s for p in problems]
    fractions = settings.sample_fractions(journey_supplement(journey, minimum))
    return tuple(section_curve(problem, [m * (1.0 + f) for f in fractions], settings.method,
                               settings.rng(leg), **settings.options())
                 for leg, (problem, m) in enumerate(zip(problems, minimum)))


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


def certify(problem: PlanningProblem, point: CurvePoint, time_s: float) -> float:
    """Certified lower bound on the energy of every profile that meets `time_s`."""
    trip = max(time_s, point.running_time_s)
    seeds = [0.5 * point.result.profile.v_mps ** 2]
    return lower_bound(replace(problem, trip_time_s=trip), seeds=seeds).energy_j


def plan_journey(journey: Journey, template: PlanningProblem, rule: str = "optimal",
                 settings: CurveSettings = CurveSettings(),
                 curves: Sequence[SectionCurve] | None = None) -> JourneyPlan:
    """Plan `journey` with `template`'s train and settings under allocation `rule`
    (optimal, proportional, uniform); `curves` reuses curves computed before."""
    problems = leg_problems(journey, template)
    check_reachable(journey, [p.track.minimum_running_time_s for p in problems])
    curves = list(curves) if curves is not None else list(
        journey_curves(journey, template, settings, problems))
    boundaries = boundaries_of(journey)
    start = boundaries[0].departure.earliest_s or 0.0
    inner = inner_points(journey, curves)
    alloc = allocate(curves, boundaries, rule, start, inner)
    if alloc.misses and rule == "optimal":
        raise InfeasibleError(f"journey {journey.name}: the windows cannot all be met: "
                              + "; ".join(m.describe() for m in alloc.misses))
    points = [leg_point(problems[i], curves[i], t, settings, i)
              for i, t in enumerate(alloc.running_time_s)]
    for r in range(settings.refine_rounds if rule == "optimal" else 0):
        curves = [c.with_points([p]) if p not in c.points else c
                  for c, p in zip(curves, points)]
        inner = inner_points(journey, curves)
        again = allocate(curves, boundaries, rule, start, inner)
        moved = np.abs(again.running_time_s - alloc.running_time_s) > REPLAN_TOL_S
        if not np.any(moved):
            break
        alloc = again
        points = [leg_point(problems[i], curves[i], t, settings, i, r + 1) if moved[i]
                  else points[i] for i, t in enumerate(alloc.running_time_s)]
    legs = tuple(
        LegPlan(journey.stops[i].name, journey.stops[i + 1].name,
                journey.stops[i].position_m, journey.section_lines[i].length_m,
                curves[i].min_time_s, float(alloc.running_time_s[i]), points[i],
                float(alloc.departure_s[i]),
                certify(problems[i], points[i], float(alloc.running_time_s[i]))
                if settings.certify and settings.method == "optimal" else math.nan)
        for i in range(journey.n_sections))
    return JourneyPlan(journey, template, settings, tuple(curves), boundaries, inner, alloc,
                       legs)


def passing_report(plan: JourneyPlan) -> list[dict[str, Any]]:
    """Time and speed at every passing point as planned, against its window and bounds."""
    out = []
    for point in plan.journey.passing_points:
        leg = plan.legs[plan.journey.section_of(point.position_m)]
        local = point.position_m - leg.start_m
        t = leg.departure_s + passing_time_s(leg.point, local)
        v = float(np.interp(local, leg.profile.s_m, leg.profile.v_mps))
        out.append({"position_m": point.position_m, "time_s": t, "speed_mps": v,
                    "meets": meets(point, t, v)})
    return out


def meets(point: TimingPoint, t: float, v: float, tol_s: float = 0.5,
          tol_mps: float = 0.05) -> bool:
    """True when time `t` and speed `v` at the point are within its window and bounds."""
    return ((point.earliest_s is None or t >= point.earliest_s - tol_s)
            and (point.latest_s is None or t <= point.latest_s + tol_s)
            and (point.min_speed_mps is None or v >= point.min_speed_mps - tol_mps)
            and (point.max_speed_mps is None or v <= point.max_speed_mps + tol_mps))
