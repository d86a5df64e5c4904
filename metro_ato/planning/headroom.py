"""The headroom of a plan to be tracked: the traction share its cells may use (from the train's
envelope and the planning grid) and its comfort caps (from the target on the average jerk).

Every planner holds a cell's traction force at its value at the start of the cell
(`metro_ato.planning.problem`): a plan at share `s` of the envelope asks s F_t,max(v_k) all
the way to v_{k+1}. Where the envelope falls with speed (the constant-power region above the
base speed, Eq. 2), F_t,max(v_{k+1}) < F_t,max(v_k), and a plan at s = 1 asks more than the
train can give over the rest of the cell: the tracked train saturates, falls behind, and has
to catch up later at a speed error. The plan stays inside the envelope over every cell when

    s <= min_v F_t,max(v_end(v)) / F_t,max(v)

where v_end(v) is the speed a full-traction cell of `step_m` reaches from v on level track
(E = v^2 / 2 grows by a ds, a = (F_t,max(v) - R_b(v)) / m (1 + gamma), Eq. 1-3).
`cell_traction_share` is that bound. `tracking_problem` plans with it (floored to 0.01) where
the trip time allows, and otherwise with the smallest share the trip time still allows (a trip
timetabled at the full-envelope minimum keeps the full envelope): the timetable comes first,
the headroom takes what is left (docs/CONTROL.md, "Plan headroom").

A tracked plan must also meet the comfort target on the average jerk J_avg (total variation
of the acceleration over the running time, Eq. 16; `COMFORT_JERK_MPS3`) itself, or no
controller can. A run from rest to rest rises to its peak acceleration a, falls back to zero
as the speed grows, and rises to its peak deceleration b: 2 a + b of variation at least (the
release at the stop is outside the measure), whatever the trip time. `comfort_caps` bounds a
and b (both scaled by one factor of the train's own peaks, so the plan keeps the shape of its
envelopes) so that this least variation is f J T_D (f the fitness's comfort-free fraction,
the rest left for what the plan and the controller add), and raises the factor, on
SHARE_RESOLUTION steps, until the minimum running time fits the trip time (the timetable
first again). Where even the smallest factor that fits leaves 2 a + b > J T_D, no plan of
these envelopes meets the target at that trip time, and `ComfortCaps.reachable` says so.
`tracking_problem(problem, J)` plans with the caps and with the average-jerk term of the
fitness (`Penalties.max_average_jerk_mps3`, whose free fraction leaves (1 - f) J to the
controller), so that the search also avoids variation the caps do not bound (a brake for a
lower limit, then a coast, then the brake to the stop). The search may find no plan on time
under that term: the heuristics' decoder follows the service braking curve, which brakes onto
a lower limit shortly before the stop, runs level and brakes again, and those two changes of
the acceleration are most of a short section's budget. `plan_for_tracking` therefore also
plans the same problem with those short plateaus bridged by one constant deceleration
(`PlanningProblem.bridge_ratio`, planning.bridging: some running time for much less
variation) and keeps the on-time comfort plan of least energy. The train itself has more
variation than its plan where the line's resistance steps and the plan regulates its force
across the step (`comfort.train_average_jerk_mps3`: its force cannot step, so its
acceleration jumps with the resistance and comes back): where that is over the budget, or
neither plan is on time, the comfort LP (planning.comfort), which budgets that variation and
so chooses where to hold the force across a step, plans the least traction work within the
budget on time; the on-time comfort plan, else the plan without the comfort headroom, is
kept only when the LP finds no plan.
"""
from __future__ import annotations

import math

from dataclasses import dataclass, replace

import numpy as np

from metro_ato.errors import InfeasibleError, require
from metro_ato.model.vehicle import Vehicle
from metro_ato.planning.api import PlanResult, plan
from metro_ato.planning.comfort import comfort_plan, train_average_jerk_mps3
from metro_ato.planning.fitness import average_jerk_mps3
from metro_ato.planning.problem import PlanningProblem
from metro_ato.planning.search import Callback

SHARE_RESOLUTION = 0.01    # the derived share is floored to this; the bisection stops at it
COMFORT_JERK_MPS3 = 0.04   # the tracking target on the average jerk (docs/CONTROL.md)


def cell_traction_share(vehicle: Vehicle, step_m: float = 10.0,
                        speed_step_mps: float = 0.05) -> float:
    """The largest traction share at which a plan on a `step_m` grid never asks more than
    the envelope over a cell (module docstring); 1 for an envelope flat in speed."""
    owner = "cell_traction_share"
    require(math.isfinite(step_m) and step_m > 0.0, "step_m", step_m, "a grid step > 0 m",
            owner)
    require(math.isfinite(speed_step_mps) and speed_step_mps > 0.0, "speed_step_mps",
            speed_step_mps, "a speed step > 0 m/s", owner)
    v = np.arange(0.0, vehicle.max_speed_mps, speed_step_mps)
    force = np.asarray(vehicle.traction.force_n(v), dtype=float)
    m = vehicle.effective_mass_kg
    if vehicle.max_acceleration_mps2 is not None:  # the capped envelope (model/dynamics.py)
        force = np.minimum(force, vehicle.max_acceleration_mps2 * m
                           + np.asarray(vehicle.davis.force_n(v), dtype=float))
    accel = (force - np.asarray(vehicle.davis.force_n(v), dtype=float)) / m
    moving = (accel > 0.0) & (force > 0.0)
    if not np.any(moving):
        return 1.0
    v, force, accel = v[moving], force[moving], accel[moving]
    v_end = np.minimum(np.sqrt(v * v + 2.0 * accel * step_m), vehicle.max_speed_mps)
    force_end = np.asarray(vehicle.traction.force_n(v_end), dtype=float)
    if vehicle.max_acceleration_mps2 is not None:
        force_end = np.minimum(force_end, vehicle.max_acceleration_mps2 * m
                               + np.asarray(vehicle.davis.force_n(v_end), dtype=float))
    return float(min(1.0, np.min(force_end / force)))


def tracking_problem(problem: PlanningProblem,
                     jerk_mps3: float | None = None) -> PlanningProblem:
    """`problem` with the derived traction share (module docstring): cell_traction_share
    floored to SHARE_RESOLUTION when its minimum running time fits the trip time, else the
    smallest share (on that resolution, at most `problem.traction_share`) whose minimum does;
    `problem` itself when not even its own share fits (its check_trip_time then says why).
    With `jerk_mps3` (None: no comfort headroom), then the comfort caps and the fitness's
    average-jerk bound for that target (`comfort_caps`; `plan_for_tracking` plans with them
    and keeps the timetable first)."""
    shared = _with_share(problem)
    if jerk_mps3 is None:
        return shared
    caps = comfort_caps(shared, jerk_mps3)
    penalties = replace(shared.penalties, max_average_jerk_mps3=jerk_mps3)
    out = replace(shared, penalties=penalties, max_acceleration_mps2=caps.acceleration_mps2,
                  max_deceleration_mps2=caps.deceleration_mps2)
    return out.under_limits(shared.track.limits) if shared.speed_limit == "safety" else out


@dataclass(frozen=True)
class ComfortCaps:
    """The comfort caps of a tracking plan (module docstring): the net acceleration and
    deceleration to plan at most (None: no cap needed), the factor on the train's peaks, the
    least variation 2 a + b over T_D they leave [m/s^3], and whether that meets the target."""
    acceleration_mps2: float | None
    deceleration_mps2: float | None
    factor: float
    least_average_jerk_mps3: float
    reachable: bool


def peak_accelerations(problem: PlanningProblem) -> tuple[float, float]:
    """(a, b): the largest net acceleration and deceleration [m/s^2] of the problem's fastest
    profile (full traction at its share, braking on its braking curve)."""
    track = problem.track
    step = np.diff(track.ceiling_e) / track.ds_m
    return float(max(np.max(step), 0.0)), float(max(-np.min(step), 0.0))


def comfort_caps(problem: PlanningProblem,
                 jerk_mps3: float = COMFORT_JERK_MPS3) -> ComfortCaps:
    """The caps for an average jerk of at most `jerk_mps3` at `problem`'s trip time (module
    docstring); `problem` is planned as it is (its traction share already chosen)."""
    require(math.isfinite(jerk_mps3) and jerk_mps3 > 0.0, "jerk_mps3", jerk_mps3,
            "an average jerk > 0 m/s^3", "comfort_caps")
    a0, b0 = peak_accelerations(problem)
    trip = problem.trip_time_s
    least = 2.0 * a0 + b0
    budget = problem.penalties.comfort_free_fraction * jerk_mps3 * trip
    if least <= budget or least <= 0.0:
        return ComfortCaps(None, None, 1.0, least / trip, True)
    limits = problem.track.limits if problem.speed_limit == "safety" else None

    def capped(factor: float) -> PlanningProblem:
        other = replace(problem, max_acceleration_mps2=factor * a0,
                        max_deceleration_mps2=factor * b0)
        return other.under_limits(limits) if limits is not None else other

    def fits(factor: float) -> bool:
        try:
            return capped(factor).track.minimum_running_time_s <= trip
        except InfeasibleError:
            return False

    lo = _on_resolution(budget / least)
    factor = lo if lo > 0.0 and fits(lo) else None
    if factor is None:   # up to the train's own peaks: the problem as given fits (or none)
        factor = _least_fitting(lo, 1.0, fits)
    if factor >= 1.0:
        return ComfortCaps(None, None, 1.0, least / trip, least <= jerk_mps3 * trip)
    return ComfortCaps(factor * a0, factor * b0, factor, factor * least / trip,
                       factor * least <= jerk_mps3 * trip)


def _with_share(problem: PlanningProblem) -> PlanningProblem:
    """`problem` with the derived traction share (`tracking_problem` without comfort)."""
    ceiling = problem.traction_share
    derived = _on_resolution(cell_traction_share(problem.vehicle, problem.step_m))
    if derived >= ceiling:
        return problem
    limits = problem.track.limits

    def fits(share: float) -> bool:
        other = replace(problem, traction_share=share).under_limits(limits)
        try:
            return other.track.minimum_running_time_s <= problem.trip_time_s
        except InfeasibleError:
            return False

    if fits(derived):
        return replace(problem, traction_share=derived).under_limits(limits)
    if not fits(ceiling):
        return problem
    return replace(problem, traction_share=_least_fitting(derived, ceiling, fits)
                   ).under_limits(limits)


def _least_fitting(lo: float, hi: float, fits) -> float:
    """The least value on SHARE_RESOLUTION in (lo, hi] that `fits`, by bisection; `lo` does
    not fit, `hi` is taken to."""
    while hi - lo > SHARE_RESOLUTION * (1.0 + 1e-9):
        mid = _on_resolution(0.5 * (lo + hi))
        if mid <= lo + 1e-12:
            break
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


def _on_resolution(share: float) -> float:
    """`share` floored to SHARE_RESOLUTION (a round number, as a parameter would be given)."""
    return round(math.floor(share / SHARE_RESOLUTION + 1e-9) * SHARE_RESOLUTION, 6)


PLAN_TIME_TOLERANCE_S = 0.25   # half the tracking target on the arrival (docs/CONTROL.md)
# The bridge ratio of the second comfort plan (planning.bridging; chosen on the planners'
# tuning set, docs/PLANNING.md "Comfort braking").
BRIDGE_RATIO = 0.6
COMFORT_BOUND_SHARE = 0.95   # a plan this close to the comfort term's free zone was shaped by it


@dataclass(frozen=True)
class TrackingPlan:
    """A plan for tracking (`plan_for_tracking`): the result, the problem it solved, its
    comfort caps, and whether it was planned with the comfort headroom (False: the planner
    found no plan within PLAN_TIME_TOLERANCE_S of the trip time with it, and the plan is the
    one without)."""
    result: PlanResult
    problem: PlanningProblem
    caps: ComfortCaps | None
    comfortable: bool


def plan_for_tracking(problem: PlanningProblem, method: str = "rr-abc", seed: int = 1,
                      budget: int | None = None, callback: Callback = None,
                      jerk_mps3: float | None = COMFORT_JERK_MPS3) -> TrackingPlan:
    """Plan `tracking_problem(problem, jerk_mps3)`, and, where the comfort term may have
    shaped that plan (`_comfort_bound`), the same problem with its short braking plateaus
    bridged (`bridged_problem`) where that changes its braking curve; of
    the plans within PLAN_TIME_TOLERANCE_S of the trip time, the one of least energy is the
    result if the train's variation on it is within the comfort budget (`_train_comfortable`).
    Otherwise, or when neither is on time, the comfort LP's plan (planning.comfort, method
    "comfort-lp") is the result where it finds one within the budget on time, else the
    on-time comfort plan. The timetable comes first: with no plan on time, when the plan
    without the comfort headroom misses the trip time by less than the first comfort plan
    does, that plan is the result (`comfortable` False)."""
    comfort = tracking_problem(problem, jerk_mps3)
    result = plan(comfort, method, rng=np.random.default_rng(seed), budget=budget,
                  callback=callback)
    if jerk_mps3 is None:
        return TrackingPlan(result, comfort, None, False)
    caps = comfort_caps(_with_share(problem), jerk_mps3)
    candidates = [(result, comfort)]
    bridged = (bridged_problem(comfort) if _comfort_bound(result, comfort) else None)
    if bridged is not None:
        other = plan(bridged, method, rng=np.random.default_rng(seed), budget=budget,
                     callback=callback)
        candidates.append((other, bridged))
    on_time = [c for c in candidates if abs(c[0].time_error_s) <= PLAN_TIME_TOLERANCE_S]
    best = min(on_time, key=lambda c: c[0].energy_j) if on_time else None
    if best is not None and _train_comfortable(*best):
        return TrackingPlan(best[0], best[1], caps, True)
    lp = comfort_plan(comfort)
    if lp is not None and abs(lp.time_error_s) <= PLAN_TIME_TOLERANCE_S:
        return TrackingPlan(lp, comfort, caps, True)
    if best is not None:
        return TrackingPlan(best[0], best[1], caps, True)
    plain = tracking_problem(problem, None)
    other = plan(plain, method, rng=np.random.default_rng(seed), budget=budget,
                 callback=callback)
    if abs(other.time_error_s) < abs(result.time_error_s) - 0.05:
        return TrackingPlan(other, plain, caps, False)
    return TrackingPlan(result, comfort, caps, True)


def _train_comfortable(result: PlanResult, problem: PlanningProblem) -> bool:
    """Whether the train's variation on `result` (`comfort.train_average_jerk_mps3`: the plan's
    own, plus what the resistance's steps add where it regulates its force across them) is
    within the comfort term's free zone."""
    pen = problem.penalties
    free = pen.comfort_free_fraction * pen.max_average_jerk_mps3
    return train_average_jerk_mps3(problem, result.profile) <= free * (1.0 + 1e-6)


def _comfort_bound(result: PlanResult, problem: PlanningProblem) -> bool:
    """Whether the comfort term may have shaped `result`: it misses the trip time by more
    than PLAN_TIME_TOLERANCE_S, or its average jerk over T_D (as the fitness reads it) is
    within COMFORT_BOUND_SHARE of the edge of the term's free zone or above it. Below, the
    search ran as without the term, and bridging (for less variation) has nothing to give."""
    if abs(result.time_error_s) > PLAN_TIME_TOLERANCE_S:
        return True
    cells_a = result.profile.a_mps2[np.newaxis, :-1]   # the last sample holds after the stop
    average = float(average_jerk_mps3(cells_a, problem.trip_time_s)[0])
    pen = problem.penalties
    return average >= COMFORT_BOUND_SHARE * pen.comfort_free_fraction * pen.max_average_jerk_mps3


def bridged_problem(problem: PlanningProblem) -> PlanningProblem | None:
    """`problem` with BRIDGE_RATIO (`PlanningProblem.bridge_ratio`, planning.bridging), None
    where that bridges no plateau of its service curve."""
    bridged = replace(problem, bridge_ratio=BRIDGE_RATIO)
    if problem.speed_limit == "safety":
        bridged = bridged.under_limits(problem.track.limits)
    if np.array_equal(bridged.track.service_curve_e, problem.track.service_curve_e):
        return None
    return bridged
