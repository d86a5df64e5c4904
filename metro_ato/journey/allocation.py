"""Running time allocated over the legs of a journey: energy-optimal, proportional, uniform.

A leg is a run the planner solves in one piece (stop to stop, or to and from a passing point
the journey is split at); between legs lie boundaries: stops (arrival window, least dwell,
departure window) and split passing points (one window). Times are linear in the legs'
running times T_l and the dwells w_b, and each leg's energy is its convex hull
E_l(T) = max_j (slope_lj T + intercept_lj) (curves.py), so the optimal allocation is a linear
program (HiGHS):

  phase 1: min sum of window violations (late or early, seconds), T_min,l <= T_l <= T_max,l,
           w_b >= least dwell;
  phase 2: min sum_l E_l(T_l) with the violations held at the phase-1 least.

Where no window binds, the optimum equalises the marginal energy per second -dE_l/dT across
legs (the multiplier of the total time). Passing points inside a leg bound t = departure +
offset + rate T_l (a linearisation of the passing time over the leg's plans, planner.py).
The baselines spread the time between consecutive timed points in proportion to the fastest
running time (`proportional`, common practice) or as equal seconds per leg (`uniform`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.optimize import linprog

from metro_ato.errors import InfeasibleError, ParameterError
from metro_ato.journey.curves import SectionCurve
from metro_ato.journey.model import TimingPoint
from metro_ato.names import one_of

RULES = ("optimal", "proportional", "uniform")
WAIT_COST_J_PER_S = 1e-3   # phase 2 prefers running slower to waiting, all else equal
VIOLATION_TOL_S = 1e-6


@dataclass(frozen=True)
class Boundary:
    """What lies at the start of leg b (b = len(legs): the end): windows on the arrival and
    the departure time, the least dwell (stops) or none (a split passing point)."""

    name: str
    arrival: TimingPoint | None = None
    departure: TimingPoint | None = None
    min_dwell_s: float = 0.0
    is_stop: bool = True


@dataclass(frozen=True)
class InnerPoint:
    """A passing point inside leg `leg`: passed at departure + offset_s + rate T_leg."""

    name: str
    leg: int
    window: TimingPoint
    offset_s: float
    rate: float


@dataclass(frozen=True)
class WindowMiss:
    """A timetable window the allocation could not meet, and by how much."""
    point: str       # e.g. "arrival at stop 7"
    kind: str        # "late" or "early"
    by_s: float
    time_s: float    # the allocated time
    bound_s: float   # the window's bound

    def describe(self) -> str:
        return (f"{self.point}: {self.kind} by {self.by_s:.2f} s ({self.time_s:.2f} s against "
                f"{'latest' if self.kind == 'late' else 'earliest'} {self.bound_s:.2f} s)")


@dataclass(frozen=True, eq=False)
class Allocation:
    """Running times and dwells per leg, the timetable they give and the predicted energy."""
    rule: str
    running_time_s: np.ndarray     # per leg
    dwell_s: np.ndarray            # per boundary (0 at the end and at passing points)
    arrival_s: np.ndarray          # per boundary (boundary 0: the start time)
    departure_s: np.ndarray        # per boundary (the end: its arrival)
    predicted_energy_j: np.ndarray  # per leg, on the hull
    misses: tuple[WindowMiss, ...]

    @property
    def lateness_s(self) -> float:
        return float(sum(m.by_s for m in self.misses))

    @property
    def total_predicted_energy_j(self) -> float:
        return float(np.sum(self.predicted_energy_j))


class _Times:
    """Arrival and departure times as affine functions of x = [T_0..T_{L-1}, w_0..w_B]."""

    def __init__(self, n_legs: int, boundaries: Sequence[Boundary], start_time_s: float):
        self.n = n_legs + len(boundaries)
        self.arrival: list[tuple[np.ndarray, float]] = []
        self.departure: list[tuple[np.ndarray, float]] = []
        coef, const = np.zeros(self.n), float(start_time_s)
        for b in range(len(boundaries)):
            if b:
                coef = self.departure[-1][0].copy()
                coef[b - 1] += 1.0
                const = self.departure[-1][1]
            self.arrival.append((coef.copy(), const))
            dep = coef.copy()
            dep[n_legs + b] += 1.0
            self.departure.append((dep, const))


def _windows(boundaries: Sequence[Boundary], inner: Sequence[InnerPoint], times: _Times,
             n_legs: int, start_known: bool):
    """(name, kind, coef, const, bound) of every window bound: kind 'late' for t <= bound,
    'early' for t >= bound."""
    rows = []

    def add(name, point, coef, const):
        if point is None:
            return
        if point.latest_s is not None:
            rows.append((name, "late", coef, const, point.latest_s))
        if point.earliest_s is not None:
            rows.append((name, "early", coef, const, point.earliest_s))

    last = len(boundaries) - 1
    for b, boundary in enumerate(boundaries):
        if b or not start_known:
            add(f"arrival at {boundary.name}", boundary.arrival, *times.arrival[b])
        if b < last and boundary.is_stop:
            add(f"departure from {boundary.name}", boundary.departure, *times.departure[b])
    for point in inner:
        coef, const = times.departure[point.leg]
        coef = coef.copy()
        coef[point.leg] += point.rate
        add(f"passing {point.name}", point.window, coef, const + point.offset_s)
    return rows


def _evaluate(rule, curves, boundaries, inner, start_time_s, x, start_known) -> Allocation:
    n_legs = len(curves)
    times = _Times(n_legs, boundaries, start_time_s)
    misses = []
    for name, kind, coef, const, bound in _windows(boundaries, inner, times, n_legs,
                                                    start_known):
        t = float(coef @ x + const)
        by = t - bound if kind == "late" else bound - t
        if by > 1e-3:
            misses.append(WindowMiss(name, kind, by, t, bound))
    running = np.asarray(x[:n_legs], dtype=float)
    dwell = np.asarray(x[n_legs:], dtype=float)
    return Allocation(
        rule=rule, running_time_s=running, dwell_s=dwell,
        arrival_s=np.array([float(c @ x + k) for c, k in times.arrival]),
        departure_s=np.array([float(c @ x + k) for c, k in times.departure]),
        predicted_energy_j=np.array([c.energy_at(t) for c, t in zip(curves, running)]),
        misses=tuple(misses))


def _optimal(curves, boundaries, inner, start_time_s, start_known) -> np.ndarray:
    n_legs, n_b = len(curves), len(boundaries)
    times = _Times(n_legs, boundaries, start_time_s)
    windows = _windows(boundaries, inner, times, n_legs, start_known)
    n_x, n_z, n_v = times.n, n_legs, len(windows)
    n = n_x + n_z + n_v
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    for j, (_, kind, coef, const, bound) in enumerate(windows):
        row = np.zeros(n)
        sign = 1.0 if kind == "late" else -1.0   # late: t - v <= bound; early: -t - v <= -bound
        row[:n_x] = sign * coef
        row[n_x + n_z + j] = -1.0
        rows.append(row)
        rhs.append(sign * (bound - const))
    for leg, curve in enumerate(curves):
        slopes, intercepts = curve.lines()
        for slope, intercept in zip(slopes, intercepts):   # slope T - z <= -intercept
            row = np.zeros(n)
            row[leg] = slope
            row[n_x + leg] = -1.0
            rows.append(row)
            rhs.append(-intercept)
    bounds = [(c.min_time_s, max(c.max_time_s, c.min_time_s)) for c in curves]
    last = n_b - 1
    for b, boundary in enumerate(boundaries):
        if boundary.is_stop and b < last:
            bounds.append((boundary.min_dwell_s, None))
        else:
            bounds.append((0.0, 0.0))
    bounds += [(None, None)] * n_z + [(0.0, None)] * n_v
    a_ub, b_ub = np.array(rows), np.array(rhs)
    cost = np.zeros(n)
    cost[n_x + n_z:] = 1.0
    first = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if first.status != 0:
        raise InfeasibleError(f"allocation: the window program failed ({first.message})")
    least = float(first.fun)
    cost = np.zeros(n)
    cost[n_x:n_x + n_z] = 1.0
    cost[n_legs:n_x] = WAIT_COST_J_PER_S
    hold = np.zeros(n)
    hold[n_x + n_z:] = 1.0
    a_ub = np.vstack([a_ub, hold])
    b_ub = np.append(b_ub, least + VIOLATION_TOL_S * (1.0 + least))
    second = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if second.status != 0:
        raise InfeasibleError(f"allocation: the energy program failed ({second.message})")
    return second.x[:n_x]


def _target(boundary: Boundary) -> float | None:
    point = boundary.arrival
    if point is None:
        return None
    return point.latest_s if point.latest_s is not None else point.earliest_s


def _spread(rule, curves, boundaries, start_time_s) -> np.ndarray:
    """The baselines: between consecutive timed boundaries, the available running time in
    proportion to T_min (proportional) or as equal extra seconds (uniform)."""
    n_legs = len(curves)
    running = np.array([c.min_time_s for c in curves])
    dwell = np.array([b.min_dwell_s if b.is_stop and i < n_legs else 0.0
                      for i, b in enumerate(boundaries)])
    departure = start_time_s
    first_dep = boundaries[0].departure
    if boundaries[0].is_stop and first_dep is not None and first_dep.earliest_s is not None:
        dwell[0] = max(dwell[0], first_dep.earliest_s - start_time_s)
    departure += dwell[0]
    leg = 0
    while leg < n_legs:
        end = next(b for b in range(leg + 1, n_legs + 1)
                   if b == n_legs or _target(boundaries[b]) is not None)
        group = range(leg, end)
        waits = sum(dwell[b] for b in range(leg + 1, end))
        target = _target(boundaries[end])
        base = float(sum(running[g] for g in group))
        if target is not None:
            spare = max(target - departure - waits - base, 0.0)
            for g in group:
                running[g] += (spare * running[g] / base if rule == "proportional"
                               else spare / len(group))
        departure += float(sum(running[g] for g in group)) + waits
        if end < n_legs:
            point = boundaries[end].departure
            wait = dwell[end]
            if point is not None and point.earliest_s is not None:
                wait = max(wait, point.earliest_s - departure)
            dwell[end] = wait
            departure += wait
        leg = end
    return np.concatenate([running, dwell])


def allocate(curves: Sequence[SectionCurve], boundaries: Sequence[Boundary],
             rule: str = "optimal", start_time_s: float = 0.0,
             inner: Sequence[InnerPoint] = (), start_known: bool = False) -> Allocation:
    """Running times and dwells of the legs (see the module doc). `start_time_s` is the
    arrival at boundary 0 (the journey origin, or the train's state); with `start_known` the
    arrival window of boundary 0 is the past and not checked."""
    if rule not in RULES:
        raise ParameterError("allocation", rule, one_of(rule, RULES))
    if len(boundaries) != len(curves) + 1:
        raise ParameterError("boundaries", len(boundaries), f"{len(curves) + 1} (one per leg "
                             "and the end)", "allocate")
    if not math.isfinite(start_time_s):
        raise ParameterError("start_time_s", start_time_s, "a finite time", "allocate")
    if rule == "optimal":
        x = _optimal(curves, boundaries, inner, start_time_s, start_known)
    else:
        x = _spread(rule, curves, boundaries, start_time_s)
    return _evaluate(rule, curves, boundaries, inner, start_time_s, x, start_known)
