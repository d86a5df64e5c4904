"""Re-plan a journey from any train state: a new allocation of the remaining time and a new
profile from the state to the next stop.

At a stop (standing, late or early) the remaining legs keep their curves; the first leg is
planned at its new time (a curve point that runs exactly that long is reused). Mid-section,
the remainder of the leg from (s, v) is a leg of its own. Its curve, for the allocation only,
is made of the tails from s of the leg's planned profiles (time and energy left after s,
corrected by the kinetic energy between their speed at s and v: an approximation) and the
exact fastest run from (s, v) on the planning grid. The remainder is then planned from (s, v)
exactly (the planner accepts any start speed up to the limit at s). The downstream legs are re-allocated with the remainder's planned time fixed.
When the windows left cannot all be met, the allocation has the least total violation, then
the least energy (allocation.py); `Replan.misses` lists what is missed and by how much.
Every problem is the plan's template's, so the re-plan minimises the plan's objective, and the
energies it allocates with (tails, the fastest run, the profile's own) are of that objective
(`Track.cell_cost`: the traction work, or the net electrical energy).

Pure: `replan(plan, state)` reads the plan and the state only and returns a new value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from metro_ato.errors import InfeasibleError, ParameterError, require
from metro_ato.journey.allocation import Allocation, Boundary, WindowMiss, allocate
from metro_ato.journey.curves import CurvePoint, SectionCurve, plan_point
from metro_ato.journey.legs import inner_points, leg_problem
from metro_ato.journey.planner import JourneyPlan, leg_point
from metro_ato.planning import PlanningProblem, PlanResult
from metro_ato.planning.problem import Track
from metro_ato.profile import SpeedProfile

AT_STOP_M = 1.0          # a train standing this close to a stop is at the stop
STANDING_MPS = 0.05


@dataclass(frozen=True)
class TrainState:
    """The train at `time_s` [s, journey time], `position_m` along the journey's line, moving
    at `speed_mps`."""

    time_s: float
    position_m: float
    speed_mps: float = 0.0

    def __post_init__(self) -> None:
        for name in ("time_s", "position_m", "speed_mps"):
            require(math.isfinite(getattr(self, name)), name, getattr(self, name),
                    "a finite number", "TrainState")
        require(self.speed_mps >= 0.0, "speed_mps", self.speed_mps, "a speed >= 0",
                "TrainState")


@dataclass(frozen=True, eq=False)
class Replan:
    """The new allocation over the remaining legs (leg 0 starts at the state) and the
    profile from the state to the next stop, in journey time and position."""

    state: TrainState
    leg: int                     # the leg the train runs on, or departs on
    at_stop: bool
    allocation: Allocation
    profile: SpeedProfile        # t_s journey time, s_m along the journey's line
    energy_j: float              # traction energy of `profile`
    objective_j: float           # `profile`'s energy of the plan's objective

    @property
    def misses(self) -> tuple[WindowMiss, ...]:
        return self.allocation.misses

    @property
    def running_time_s(self) -> float:
        return self.profile.running_time_s

    @property
    def remaining_energy_j(self) -> float:
        """This profile's energy plus the hull energy of the legs after it, of the plan's
        objective."""
        return self.objective_j + float(np.sum(self.allocation.predicted_energy_j[1:]))


def locate(plan: JourneyPlan, state: TrainState) -> tuple[int, bool]:
    """(leg, at_stop) of the state: the leg it runs on, or departs on when it stands at a
    stop; raises when it is outside the journey."""
    first, last = plan.legs[0].start_m, plan.legs[-1].leg.end_m
    if not first - AT_STOP_M <= state.position_m < last - 1e-6:
        raise ParameterError("position_m", state.position_m, f"a position before the last "
                             f"stop, in [{first:g}, {last:g}) m", "TrainState")
    if state.speed_mps <= STANDING_MPS:
        for i, leg in enumerate(plan.legs):
            if plan.boundaries[i].is_stop and abs(state.position_m - leg.start_m) <= AT_STOP_M:
                return i, True
    return plan.leg_of(state.position_m), False


def cell_objective_j(track: Track, v_mps: np.ndarray) -> np.ndarray:
    """The objective's energy [J] of each cell of a path on `track`'s grid with speeds `v_mps`
    at the grid points (`Track.cell_cost`: the traction work, or the net electrical energy)."""
    v = np.asarray(v_mps, dtype=float)
    e = 0.5 * v * v
    force = track.cell_force(e)
    dt = 2.0 * track.ds_m / np.maximum(v[:-1] + v[1:], 1e-9)
    return track.cell_cost(v[:-1], force, dt) * track.m_eff_kg


def _objective_to(track: Track, point: CurvePoint, position_m: float) -> tuple[float, float]:
    """(time, energy of the objective) of the point's plan from its start to `position_m`."""
    p = point.plan.profile
    t = float(np.interp(position_m, p.s_m, p.t_s - p.t_s[0]))
    spent = np.concatenate([[0.0], np.cumsum(cell_objective_j(track, p.v_mps))])
    return t, float(np.interp(position_m, p.s_m, spent))


def fastest_from(problem: PlanningProblem, speed_mps: float) -> CurvePoint:
    """Flat-out from `speed_mps` at the start of `problem`'s line on its grid (full traction
    capped by the braking curve; Track.ceiling_e from a moving start); its energy is of the
    problem's objective."""
    track = problem.track
    e = np.empty(track.n_cells + 1)
    e[0] = min(0.5 * speed_mps ** 2, track.brake_curve_e[0]) if speed_mps > 0 else 0.0
    for k in range(track.n_cells):
        v = np.sqrt(np.array([2.0 * e[k]]))
        e[k + 1] = min(e[k] + track.ds_m * float(track.traction_accel(k, v)[0]),
                       track.brake_curve_e[k + 1])
    v = np.sqrt(2.0 * np.maximum(e, 0.0))
    if np.any(v[1:-1] <= 1e-6):
        raise InfeasibleError(f"{problem.vehicle.name} cannot reach the stop from "
                              f"{speed_mps:.2f} m/s on {problem.line.name}")
    time_s = float(np.sum(2.0 * track.ds_m / (v[:-1] + v[1:])))
    return CurvePoint(time_s, time_s, float(np.sum(cell_objective_j(track, v))), math.nan)


def _remainder_curve(plan: JourneyPlan, leg: int, local_m: float, speed_mps: float,
                     fastest: CurvePoint) -> SectionCurve:
    """For the allocation: the tails after `local_m` of the leg's plans (their energy of the
    objective), each corrected by the kinetic energy between its speed there and the train's
    (a train slower than the tail needs that much more traction to join it, a faster one that
    much less, down to 0 for the traction work; drawn through the traction chain for "net")."""
    track = leg_problem(plan.template, plan.journey, plan.legs[leg].leg).track
    m_eff = plan.template.vehicle.effective_mass_kg
    tails = []
    for point in plan.curves[leg].points:
        if point.result is None:
            continue
        t, spent = _objective_to(track, point, local_m)
        p = point.plan.profile
        v_tail = float(np.interp(local_m, p.s_m, p.v_mps))
        kinetic = 0.5 * m_eff * (v_tail ** 2 - speed_mps ** 2)
        if track.net:
            energy = point.energy_j - spent + kinetic / track.traction_efficiency
        else:
            energy = max(point.energy_j - spent + kinetic, 0.0)
        if point.running_time_s - t > fastest.running_time_s:
            tails.append(CurvePoint(point.running_time_s - t, point.running_time_s - t,
                                    energy, math.nan))
    return SectionCurve(fastest.running_time_s, (fastest, *tails), "tails")


def _tail(result: PlanResult, track: Track, from_m: float):
    """Profile arrays (positions relative to `from_m`), traction, traction energy and energy
    of the objective of `result` (planned on `track`) from its grid point nearest `from_m`
    on."""
    p = result.profile
    k = int(np.argmin(np.abs(p.s_m - from_m)))
    arrays = {"t_s": p.t_s[k:] - p.t_s[k], "s_m": p.s_m[k:] - from_m, "v_mps": p.v_mps[k:],
              "a_mps2": p.a_mps2[k:], "mode": p.mode[k:]}
    traction = result.traction_n[k:]
    energy = float(np.sum(np.maximum(traction[:-1], 0.0) * np.diff(p.s_m[k:])))
    objective = float(np.sum(cell_objective_j(track, p.v_mps)[k:]))
    return arrays, traction, energy, objective


def _remainder(plan: JourneyPlan, state: TrainState, leg: int):
    """The leg from the state to the end of leg `leg` (its end speed kept)."""
    spec = plan.legs[leg].leg
    return replace(spec, start_m=state.position_m, from_name="train",
                   start_speed_mps=state.speed_mps)


def remainder_problem(plan: JourneyPlan, state: TrainState, leg: int,
                      start_speed_mps: float) -> PlanningProblem:
    """The problem from the state's position on to the end of leg `leg`, starting at
    `start_speed_mps`, under the leg's own safety limits from there on (as the leg was
    planned; `SafetyLimits.part`)."""
    spec = replace(_remainder(plan, state, leg), start_speed_mps=start_speed_mps)
    problem = leg_problem(plan.template, plan.journey, spec)
    if problem.speed_limit != "safety":
        return problem
    whole = plan.legs[leg]
    local = state.position_m - whole.start_m
    limits = leg_problem(plan.template, plan.journey, whole.leg).track.limits
    return problem.under_limits(limits.part(local, local + problem.line.length_m))


def _plan_remainder(plan: JourneyPlan, state: TrainState, leg: int, time_s: float):
    """(profile arrays, traction, traction energy, energy of the objective) from the state
    exactly to the leg's end."""
    settings = plan.settings
    problem = remainder_problem(plan, state, leg, state.speed_mps)
    trip = max(time_s, problem.track.minimum_running_time_s * (1.0 + 1e-6))
    result = plan_point(problem, trip, settings.method, settings.rng(leg, 7),
                        **settings.options()).plan
    return _tail(result, problem.track, 0.0)


def _boundaries(plan: JourneyPlan, leg: int, at_stop: bool, state: TrainState):
    rest = plan.boundaries[leg + 1:]
    if at_stop:
        first = plan.boundaries[leg]
        return (Boundary(first.name, None, first.departure, 0.0, True),) + rest
    return (Boundary(f"train at {state.position_m:.0f} m", None, None, 0.0, False),) + rest


def _inner(plan: JourneyPlan, leg: int, curves, at_stop: bool):
    """Passing windows of the legs left (inside the remainder of a leg: checked only)."""
    specs = [lp.leg for lp in plan.legs[leg:]]
    inner = inner_points(plan.journey, specs, [plan.curves[leg]] + list(curves[1:]),
                         plan.split)
    return inner if at_stop else tuple(p for p in inner if p.leg > 0)


def reallocate(plan: JourneyPlan, state: TrainState) -> tuple[Allocation, int, bool]:
    """The allocation of the remaining time from `state` (no profile is planned)."""
    leg, at_stop = locate(plan, state)
    curves = list(plan.curves[leg:])
    if not at_stop:
        fastest = fastest_from(remainder_problem(plan, state, leg, 0.0), state.speed_mps)
        curves[0] = _remainder_curve(plan, leg, state.position_m - plan.legs[leg].start_m,
                                     state.speed_mps, fastest)
    return allocate(curves, _boundaries(plan, leg, at_stop, state), "optimal", state.time_s,
                    _inner(plan, leg, curves, at_stop), start_known=True), leg, at_stop


def replan(plan: JourneyPlan, state: TrainState) -> Replan:
    """A new allocation and the profile from `state` to the next stop (see the module doc)."""
    alloc, leg, at_stop = reallocate(plan, state)
    first_time = float(alloc.running_time_s[0])
    if at_stop:
        problem = leg_problem(plan.template, plan.journey, plan.legs[leg].leg)
        point = leg_point(problem, plan.curves[leg], first_time, plan.settings, leg, 7)
        arrays, traction, energy, objective = _tail(point.plan, problem.track, 0.0)
        start_m = plan.legs[leg].start_m
    else:
        arrays, traction, energy, objective = _plan_remainder(plan, state, leg, first_time)
        start_m = state.position_m
    running = float(arrays["t_s"][-1])
    if abs(running - first_time) > 1e-6:   # the legs after get what the first one leaves
        curves = [SectionCurve(running, (CurvePoint(running, running, objective, math.nan),),
                               "fixed")] + list(plan.curves[leg + 1:])
        alloc = allocate(curves, _boundaries(plan, leg, at_stop, state), "optimal",
                         state.time_s, _inner(plan, leg, curves, at_stop), start_known=True)
    departure = float(alloc.departure_s[0])
    profile = SpeedProfile.from_arrays(
        {**arrays, "t_s": arrays["t_s"] + departure, "s_m": arrays["s_m"] + start_m},
        method=plan.settings.method, leg=leg)
    return Replan(state, leg, at_stop, alloc, profile, energy, objective)
