"""One entry point over every planning method: `plan(problem, method=..., rng=..., ...)`.

Methods are a plain registry (`METHODS`); each returns the same frozen `PlanResult` with
scipy's field names (x, fun, success, message, nit, nfev) and the domain fields. The
population methods share one evaluation budget rule, so a comparison is one loop.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from metro_ato.errors import InfeasibleError, ParameterError
from metro_ato.metrics import average_jerk_mps3, traction_energy_j
from metro_ato.model.energy import ElectricalEnergy
from metro_ato.names import one_of
from metro_ato.planning.bee_colony import ABC_SETTINGS, RR_ABC_SETTINGS, bee_colony
from metro_ato.planning.cruise import solve_cruise
from metro_ato.planning.decoding import decode, profile_arrays
from metro_ato.planning.fitness import Objective, score
from metro_ato.planning.ga import GaSettings, genetic_algorithm
from metro_ato.planning.optimal import (
    GAP_TARGET,
    TIME_TOLERANCE_S,
    certified_gap,
    curve_paths,
    solve_optimal,
    solve_optimal_times,
)
from metro_ato.planning.problem import PlanningProblem
from metro_ato.planning.search import Callback
from metro_ato.profile import SpeedProfile

DEFAULT_BUDGET = 6000
OPTIMAL_OPTIONS = ("levels", "batch", "certify", "polish_path")
# objective_factory(problem, budget) -> the Objective a population search calls
ObjectiveFactory = Callable[[PlanningProblem, int], Objective]


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A planned speed profile with its energy, running time, fitness (Eq. 18) and certificate."""
    x: np.ndarray | None          # decision vector in the unit cube (None: optimal)
    fun: float                    # fitness of Eq. 18 [J] (E: the problem's objective)
    success: bool
    message: str
    nit: int
    nfev: int
    method: str
    profile: SpeedProfile
    traction_n: np.ndarray        # per profile sample (the last is 0)
    energy_j: float
    running_time_s: float
    time_error_s: float           # T_D - T_R (Eq. 14)
    avg_jerk_mps3: float
    peak_jerk_mps3: float
    wall_time_s: float
    lower_bound_j: float | None = None   # of the problem's objective
    electrical: ElectricalEnergy | None = None   # energy at the current collector
    history: tuple[tuple[int, float], ...] = ()   # (nfev, best fitness [J])
    details: dict[str, Any] = field(default_factory=dict)


def _population(search: Callable, settings_default):
    def run(problem, rng, budget, callback, objective_factory, **options):
        if rng is None:
            raise ParameterError("rng", None, "a numpy.random.Generator (randomness is injected)",
                                 "plan")
        try:
            settings = replace(settings_default, **options)
        except TypeError as exc:
            raise ParameterError("options", sorted(options), f"fields of "
                                 f"{type(settings_default).__name__}: {exc}", "plan") from None
        objective = objective_factory(problem, budget or DEFAULT_BUDGET)
        scale = problem.track.energy_scale_j
        offset = problem.track.net_offset_j
        inner = None if callback is None else (
            lambda it, nf, best: callback(it, nf, best * scale - offset))
        out = search(objective, rng, settings, inner)
        offset = problem.track.net_offset_j
        history = tuple((nf, best * scale - offset) for nf, best in out.history)
        return out.x, out.nit, out.nfev, out.message, history, None, {}
    return run


def _cruise(problem, rng, budget, callback, objective_factory, **options):
    _no_options("cruise", options)
    x, nfev = solve_cruise(problem)
    return x, 1, nfev, "uniform cruise speed bisected to the trip time", (), None, {}


def _optimal(problem, rng, budget, callback, objective_factory, **options):
    unknown = sorted(set(options) - set(OPTIMAL_OPTIONS))
    if unknown:
        raise ParameterError("options", unknown, "options of optimal: "
                             + ", ".join(OPTIMAL_OPTIONS), "plan")
    sol = solve_optimal(problem, callback=callback, **options)
    details, bound = _optimal_details(sol)
    return None, sol.solves, sol.solves, sol.message, (), bound, details


def _no_options(method: str, options: dict) -> None:
    if options:
        raise ParameterError("options", sorted(options), f"no options for method {method}",
                             "plan")


METHODS: dict[str, Callable] = {
    "rr-abc": _population(bee_colony, RR_ABC_SETTINGS),
    "abc": _population(bee_colony, ABC_SETTINGS),
    "ga": _population(genetic_algorithm, GaSettings()),
    "cruise": _cruise,
    "optimal": _optimal,
}


def _check_heuristic_start(problem: PlanningProblem) -> None:
    """The decoders brake along the service curve (`braking_margin` of F_b,max): a start above
    it could only be decoded by braking harder than the envelope allows."""
    track = problem.track
    e0 = 0.5 * problem.start_speed_mps ** 2
    if e0 > track.service_curve_e[0] * (1.0 + 1e-9) + 1e-9:
        v_max = math.sqrt(2.0 * track.service_curve_e[0])
        raise InfeasibleError(
            f"start speed {problem.start_speed_mps:g} m/s is above the service braking curve "
            f"({v_max:.2f} m/s at the start) the heuristic planners brake along: choose a start "
            f"speed <= {v_max:.2f} m/s or method 'optimal' (full braking)")


def check_method(method: str) -> None:
    """Raise ParameterError naming the methods unless `method` is one of them."""
    if method not in METHODS:
        raise ParameterError("method", method, one_of(str(method), METHODS), "plan")


def plan(problem: PlanningProblem, method: str = "rr-abc", rng: np.random.Generator | None = None,
         budget: int | None = None, callback: Callback = None, **options: Any) -> PlanResult:
    """Plan a speed profile for `problem` with `method` (see METHODS)."""
    return plan_with(problem, method, rng, budget, callback, Objective, **options)


def plan_with(problem: PlanningProblem, method: str, rng: np.random.Generator | None,
              budget: int | None, callback: Callback, objective_factory: ObjectiveFactory,
              **options: Any) -> PlanResult:
    """`plan` with the population searches' objective built by `objective_factory` (for
    example one that shares its fitness batches with other searches: `batch.plan_many`)."""
    check_method(method)
    if budget is not None and (isinstance(budget, bool)
                               or not isinstance(budget, (int, np.integer)) or budget < 1):
        raise ParameterError("budget", budget, "a positive integer number of evaluations", "plan")
    problem.check_trip_time()
    if method != "optimal":
        _check_heuristic_start(problem)
    start = time.perf_counter()
    x, nit, nfev, message, history, bound, details = METHODS[method](
        problem, rng, budget, callback, objective_factory, **options)
    return plan_result(problem, method, x, nit, nfev, message, history, bound, details,
                       time.perf_counter() - start)


def _optimal_details(sol) -> tuple[dict[str, Any], float | None]:
    details = {"multiplier_j_per_s": sol.multiplier_j_per_s, "levels": sol.levels,
               "dp_energy_j": sol.dp_energy_j, "dp_time_s": sol.dp_time_s,
               "polish_iterations": sol.polish_iterations, "bound_rounds": sol.bound_rounds,
               "e": sol.e, "a": sol.a_mps2, "mode": sol.mode}
    return details, None if math.isnan(sol.lower_bound_j) else sol.lower_bound_j


def plan_times(problem: PlanningProblem, trip_times_s, **options: Any) -> list[PlanResult]:
    """The exact method's plans of `problem` at each of `trip_times_s` (each above the
    minimum running time), from one DP grid and sweep shared by all of them
    (`optimal.solve_optimal_times`; options as for method "optimal")."""
    unknown = sorted(set(options) - set(OPTIMAL_OPTIONS))
    if unknown:
        raise ParameterError("options", unknown, "options of optimal: "
                             + ", ".join(OPTIMAL_OPTIONS), "plan_times")
    start = time.perf_counter()
    solutions = solve_optimal_times(problem, trip_times_s, **options)
    wall = (time.perf_counter() - start) / max(len(solutions), 1)
    out = []
    for t, sol in zip(np.atleast_1d(trip_times_s), solutions):
        details, bound = _optimal_details(sol)
        out.append(plan_result(problem.with_trip_time(float(t)), "optimal", None,
                               sol.solves, sol.solves, sol.message, (), bound, details, wall))
    return out


def plan_curve(problem: PlanningProblem, trip_times_s, known=(),
               **options: Any) -> list[PlanResult]:
    """The exact method's DP paths over the span of `trip_times_s` (`optimal.curve_paths`;
    options levels and batch), each as the plan at its own running time (neither polished
    nor certified)."""
    unknown = sorted(set(options) - {"levels", "batch"})
    if unknown:
        raise ParameterError("options", unknown, "options of a curve: levels, batch",
                             "plan_curve")
    start = time.perf_counter()
    solutions = curve_paths(problem, trip_times_s, known=known, **options)
    wall = (time.perf_counter() - start) / max(len(solutions), 1)
    out = []
    for sol in solutions:
        details, bound = _optimal_details(sol)
        out.append(plan_result(problem.with_trip_time(sol.time_s), "optimal", None,
                               sol.solves, sol.solves, sol.message, (), bound, details, wall))
    return out


def plan_result(problem, method, x, nit, nfev, message, history, bound, details,
                wall) -> PlanResult:
    """The PlanResult of a method's solution (decision vector x, or the exact method's path
    in `details`)."""
    track = problem.track
    if x is not None:
        batch, modes = decode(problem, x[None, :], modes=True)
        e, a, mode = batch.e[0], batch.a_mps2[0], modes[0]
        fun = float(score(problem, x[None, :]).fitness_j[0]) - track.net_offset_j
        peak = float(batch.peak_jerk_mps3[0])
    else:
        e, a, mode = details.pop("e"), details.pop("a"), details.pop("mode")
        fun = float("nan")
        peak = float("nan")
    arrays = profile_arrays(track, e, a, mode)
    v = arrays["v_mps"]
    traction = np.append(np.maximum(track.m_eff_kg * track.cell_force(e), 0.0), 0.0)
    energy = traction_energy_j(arrays["s_m"], traction)
    running = float(arrays["t_s"][-1])
    electrical = track.electrical_energy(e)
    if x is None:
        fun = electrical.net_j if track.net else energy
        dt = np.diff(arrays["t_s"])
        width = 0.5 * (dt[:-1] + dt[1:])
        peak = float(np.max(np.abs(np.diff(a)) / width))
    error = problem.trip_time_s - running
    pen = problem.penalties
    if method == "optimal":
        gap = math.nan if bound is None else certified_gap(problem, fun, bound, electrical)
        success = abs(error) <= TIME_TOLERANCE_S and (bound is None or gap <= GAP_TARGET)
    else:
        success = abs(error) <= pen.max_time_error_s and peak <= pen.max_jerk_mps3
        if not success:
            message += (f"; constraint missed: |T_error| = {abs(error):.2f} s (max "
                        f"{pen.max_time_error_s:g}), peak jerk {peak:.2f} m/s^3 (max "
                        f"{pen.max_jerk_mps3:g})")
    meta = {"method": method, "trip_time_s": problem.trip_time_s,
            "speed_limit": problem.speed_limit, "line": problem.line.name,
            "train": problem.vehicle.name}
    profile = SpeedProfile.from_arrays(arrays, **meta)
    return PlanResult(x=None if x is None else np.array(x), fun=fun, success=bool(success),
                      message=message, nit=int(nit), nfev=int(nfev), method=method,
                      profile=profile, traction_n=traction, energy_j=energy,
                      running_time_s=running, time_error_s=error,
                      avg_jerk_mps3=average_jerk_mps3(arrays["t_s"], arrays["a_mps2"]),
                      peak_jerk_mps3=peak, wall_time_s=wall, lower_bound_j=bound,
                      history=history, details=details, electrical=electrical)

