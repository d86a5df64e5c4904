"""Each section's energy against running time, and the convex lower hull allocation uses.

A point is one plan of the section at a requested trip time: its running time, energy of the
problem's objective (the traction work, or with the objective "net" the net electrical
energy) and (exact method) certified lower bound of that objective, which holds for every
profile of the grid model that meets the requested time. The fastest run (flat-out under the
speed limit) is a point at the minimum running time for free. The hull of the points (running time, energy) is
convex and piecewise linear, so allocating time over sections is a linear program; its
slopes are the marginal energy per second the optimal allocation equalises.
`section_curve` is the one place curves are computed; with the exact method its samples
share one DP grid and sweep (`plan_points`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Sequence

import numpy as np

from metro_ato.errors import InfeasibleError
from metro_ato.planning import PlanningProblem, PlanResult, plan
from metro_ato.planning.api import plan_curve, plan_times
from metro_ato.planning.hull import lower_hull_indices


@dataclass(frozen=True, eq=False)
class CurvePoint:
    """One point of a section's energy-time curve: the plan at a requested running time."""
    requested_time_s: float
    running_time_s: float
    energy_j: float
    lower_bound_j: float            # NaN when the method certifies none
    result: PlanResult | None = None  # None: the fastest run

    @property
    def plan(self) -> PlanResult:
        """The plan behind the point (the fastest run and derived points have none)."""
        if self.result is None:
            raise InfeasibleError(f"the curve point at {self.running_time_s:.2f} s has no "
                                  "planned profile")
        return self.result


@dataclass(frozen=True, eq=False)
class SectionCurve:
    """Points of one section, sorted by running time, and their convex lower hull."""

    min_time_s: float
    points: tuple[CurvePoint, ...]
    method: str

    def __post_init__(self) -> None:
        if not self.points:
            raise InfeasibleError("a section curve needs at least one planned point")
        ordered = tuple(sorted(self.points, key=lambda p: p.running_time_s))
        object.__setattr__(self, "points", ordered)

    @cached_property
    def _hull(self) -> tuple[np.ndarray, np.ndarray]:
        t = np.array([p.running_time_s for p in self.points])
        e = np.array([p.energy_j for p in self.points])
        keep = lower_hull_indices(t, e)
        return t[keep].copy(), e[keep].copy()

    @property
    def hull_time_s(self) -> np.ndarray:
        return self._hull[0]

    @property
    def hull_energy_j(self) -> np.ndarray:
        return self._hull[1]

    @property
    def max_time_s(self) -> float:
        return float(self._hull[0][-1])

    def energy_at(self, time_s: float) -> float:
        """Hull energy at `time_s` (clamped to the sampled range)."""
        return float(np.interp(time_s, *self._hull))

    def marginal_j_per_s(self, time_s: float) -> float:
        """dE/dT of the hull just right of `time_s` (<= 0 where more time saves energy)."""
        t, e = self._hull
        if len(t) < 2:
            return 0.0
        k = int(np.clip(np.searchsorted(t, time_s, side="right") - 1, 0, len(t) - 2))
        return float((e[k + 1] - e[k]) / (t[k + 1] - t[k]))

    def lines(self) -> tuple[np.ndarray, np.ndarray]:
        """(slope, intercept) of each hull segment: E(T) = max_j slope_j T + intercept_j."""
        t, e = self._hull
        if len(t) < 2:
            return np.zeros(1), np.array([e[0]])
        slope = np.diff(e) / np.diff(t)
        return slope, e[:-1] - slope * t[:-1]

    def with_points(self, points: Sequence[CurvePoint]) -> "SectionCurve":
        return SectionCurve(self.min_time_s, self.points + tuple(points), self.method)

    def nearest(self, time_s: float) -> CurvePoint | None:
        """The planned point (with a profile) whose running time is closest to `time_s`."""
        planned = [p for p in self.points if p.result is not None]
        if not planned:
            return None
        return min(planned, key=lambda p: abs(p.running_time_s - time_s))


def fastest_point(problem: PlanningProblem) -> CurvePoint:
    """The flat-out run of the grid model: the least running time and its energy."""
    track = problem.track
    energy = (track.electrical_energy(track.ceiling_e).net_j if track.net
              else track.energy_scale_j)
    return CurvePoint(track.minimum_running_time_s, track.minimum_running_time_s, energy,
                      math.nan)


def _as_point(problem: PlanningProblem, time_s: float, result: PlanResult) -> CurvePoint:
    bound = math.nan if result.lower_bound_j is None else result.lower_bound_j
    energy = result.electrical.net_j if problem.track.net else result.energy_j
    return CurvePoint(time_s, result.running_time_s, energy, bound, result)


def plan_point(problem: PlanningProblem, time_s: float, method: str = "optimal",
               rng: np.random.Generator | None = None, **options: Any) -> CurvePoint:
    """One plan of the section at `time_s`, as a curve point."""
    result = plan(problem.with_trip_time(time_s), method, rng=rng, **options)
    return _as_point(problem, time_s, result)


def _sweeps_only(method: str, options: dict[str, Any]) -> bool:
    """Whether the samples are the exact method's DP paths themselves (no polish, no bound)."""
    return (method == "optimal" and options.get("polish_path") is False
            and options.get("certify") is False)


def plan_points(problem: PlanningProblem, times_s: Sequence[float], method: str = "optimal",
                rng: np.random.Generator | None = None, curve: SectionCurve | None = None,
                **options: Any) -> list[CurvePoint]:
    """Plans of the section for `times_s` (above its minimum running time). The exact
    method's DP paths (options polish_path and certify False) are the paths of one sweep
    spread over the span of `times_s`, each at its own running time (`planning.plan_curve`;
    the multipliers of `curve`'s points bracket the sweep where they can); with the polish,
    one plan per time from one shared sweep (`planning.plan_times`); the other methods plan
    time by time. A time the planner refuses is left out."""
    times = [float(t) for t in times_s]
    if not times:
        return []
    if _sweeps_only(method, options):
        known = [] if curve is None else [
            (p.plan.details["multiplier_j_per_s"], p.running_time_s) for p in curve.points
            if p.result is not None and "multiplier_j_per_s" in p.result.details]
        rest = {k: v for k, v in options.items() if k not in ("polish_path", "certify")}
        results = plan_curve(problem, times, known, **rest)
        return [_as_point(problem, r.running_time_s, r) for r in results]
    if method == "optimal" and len(times) > 1:
        try:
            results = plan_times(problem, times, **options)
        except InfeasibleError:
            pass
        else:
            return [_as_point(problem, t, r) for t, r in zip(times, results)]
    points = []
    for time_s in times:
        try:
            points.append(plan_point(problem, time_s, method, rng, **options))
        except InfeasibleError:
            continue
    return points


def section_curve(problem: PlanningProblem, times_s: Sequence[float], method: str = "optimal",
                  rng: np.random.Generator | None = None, **options: Any) -> SectionCurve:
    """The curve of `problem`'s section from plans at `times_s` (and the fastest run);
    times below the minimum running time are skipped."""
    minimum = problem.track.minimum_running_time_s
    times = [float(t) for t in times_s if t > minimum]
    points = [fastest_point(problem)] + plan_points(problem, times, method, rng, **options)
    return SectionCurve(minimum, tuple(points), method)
