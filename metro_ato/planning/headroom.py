"""The traction share a tracking plan may use, from the train's envelope and the planning grid.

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
"""
from __future__ import annotations

import math

from dataclasses import replace

import numpy as np

from metro_ato.errors import InfeasibleError, require
from metro_ato.model.vehicle import Vehicle
from metro_ato.planning.problem import PlanningProblem

SHARE_RESOLUTION = 0.01    # the derived share is floored to this; the bisection stops at it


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


def tracking_problem(problem: PlanningProblem) -> PlanningProblem:
    """`problem` with the derived traction share (module docstring): cell_traction_share
    floored to SHARE_RESOLUTION when its minimum running time fits the trip time, else the
    smallest share (on that resolution, at most `problem.traction_share`) whose minimum does;
    `problem` itself when not even its own share fits (its check_trip_time then says why)."""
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
    lo, hi = derived, ceiling   # lo does not fit, hi does
    while hi - lo > SHARE_RESOLUTION * (1.0 + 1e-9):
        mid = _on_resolution(0.5 * (lo + hi))
        if mid <= lo + 1e-12:
            break
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return replace(problem, traction_share=hi).under_limits(limits)


def _on_resolution(share: float) -> float:
    """`share` floored to SHARE_RESOLUTION (a round number, as a parameter would be given)."""
    return round(math.floor(share / SHARE_RESOLUTION + 1e-9) * SHARE_RESOLUTION, 6)
