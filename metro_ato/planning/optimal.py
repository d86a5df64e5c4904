"""The energy optimum of the grid model for a trip time, with a certified lower bound.

min sum_k F_k ds over the paths of the grid model (`problem.py`) that meet T_D (with the
objective "net": the net electrical energy, `Track.cell_cost`), in three stages:

1. global (`dynamic_program.py`): dynamic programming over (s, E = v^2/2) with the time
   priced by a Lagrange multiplier lambda; one pass solves a batch of multipliers spread over
   six decades, a second pass a batch inside the bracket around T_D. The feasible path that
   runs longest within T_D starts the next stage (the fastest profile if none does).
2. local (`polish.py`): sequential linear programs on inner restrictions of the grid model
   around the path, each solution a feasible path meeting T_D with less energy; they end on
   the time constraint, so T_R = T_D up to the LP's rounding.
3. certificate (`bound.py`): a linear relaxation of the grid model that every path meeting T_D
   satisfies; its optimum is below the energy of every profile planned on the grid.

No jerk limit applies here: the optimum bounds the jerk-limited heuristics from below.
`energy_time_curve` solves several trip times with one sweep (the multiplier sweep yields the
energy-versus-time curve of the section, each point with its bound).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from metro_ato.errors import InfeasibleError, ParameterError, require
from metro_ato.model.energy import ElectricalEnergy
from metro_ato.planning import dynamic_program as dp
from metro_ato.planning.bound import lower_bound
from metro_ato.planning.hull import lower_hull_indices
from metro_ato.planning.polish import polish
from metro_ato.planning.problem import PlanningProblem, Track
from metro_ato.sim.modes import Mode

GAP_TARGET = 0.005        # certified gap (energy - bound) / bound (`certified_gap`)
TIME_TOLERANCE_S = 0.05   # |T_R - T_D|
FIRST_DECADES = (-3.0, 3.0)   # first multiplier batch: E_ref / T_D times 10^these


@dataclass(frozen=True)
class OptimalSolution:
    """The exact method's profile in v^2/2 per cell, its energy, time and certified bound."""
    e: np.ndarray            # (n+1,) v^2/2 along the profile
    a_mps2: np.ndarray       # (n,)
    mode: np.ndarray         # (n,)
    energy_j: float
    time_s: float
    lower_bound_j: float     # certified (bound.py); NaN without certify
    multiplier_j_per_s: float  # of the DP path the polish started from
    levels: int              # E levels per grid point of the DP
    solves: int              # multipliers solved by the DP
    dp_energy_j: float       # the DP path's energy and time before the polish
    dp_time_s: float
    polish_iterations: int
    bound_rounds: int = 0
    message: str = ""


def path_modes(track: Track, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cells' accelerations and driving modes of the grid path E."""
    acc = np.diff(e) / track.ds_m
    force = track.cell_force(e)
    mode = np.where(force < -1e-6, Mode.BRAKE,
                    np.where(force <= 1e-6, Mode.COAST,
                             np.where(acc > 1e-4, Mode.TRACTION, Mode.CRUISE))).astype(np.int8)
    return acc, mode


def _first_batch(track: Track, trip_time_s: float, count: int) -> np.ndarray:
    lam0 = track.energy_scale_j / max(trip_time_s, 1.0)
    return lam0 * np.logspace(*FIRST_DECADES, count)


def _bracket(paths: list[dp.DpPath], target_s: float, count: int) -> np.ndarray | None:
    """Multipliers between the largest one that runs late and the smallest that meets T."""
    lam = np.array([p.multiplier_j_per_s for p in paths])
    t = np.array([p.time_s for p in paths])
    late, ok = lam[t > target_s], lam[t <= target_s]
    if ok.size == 0:
        return np.max(lam) * np.logspace(0.5, 4.0, count)
    if late.size == 0:
        return np.min(lam) * np.logspace(-4.0, -0.5, count)
    lo, hi = float(late.max()), float(ok.min())
    if hi <= lo:
        return None
    return np.geomspace(lo, hi, count + 2)[1:-1]


def _best_start(track: Track, paths: list[dp.DpPath], target_s: float) -> dp.DpPath:
    """The feasible path that runs longest within T (least energy on ties); the fastest
    profile when none meets T."""
    ok = [p for p in paths if p.time_s <= target_s]
    if ok:
        return max(ok, key=lambda p: (round(p.time_s, 9), -p.energy_j))
    e = np.maximum(track.ceiling_e, 0.0)
    work, time = dp.path_totals(track, e)
    return dp.DpPath(e, float(work), float(time), math.inf)


def _check_options(levels: int, batch: int) -> None:
    require(isinstance(levels, int) and levels >= 20, "levels", levels, "an integer >= 20",
            "solve_optimal")
    require(isinstance(batch, int) and batch >= 4, "batch", batch, "an integer >= 4",
            "solve_optimal")


def _dp_paths(problem: PlanningProblem, targets_s: list[float], levels: int, batch: int,
              callback=None) -> tuple[list[dp.DpPath], int]:
    """DP paths of a first batch of multipliers and of a second batch inside the bracket of
    every target trip time (all second batches in one backward pass)."""
    track = problem.track
    grid = dp.LevelGrid(problem, levels)
    paths = dp.sweep(grid, _first_batch(track, float(np.median(targets_s)), batch))
    solves = len(paths)
    if callback is not None:
        callback(1, solves, min(p.energy_j for p in paths))
    second = [b for b in (_bracket(paths, t, batch) for t in targets_s) if b is not None]
    if second:
        more = dp.sweep(grid, np.concatenate(second))
        solves += len(more)
        paths += more
        if callback is not None:
            callback(2, solves, min(p.energy_j for p in more))
    return paths, solves


def _solve_from(problem: PlanningProblem, start: dp.DpPath, target_s: float, levels: int,
                solves: int, certify: bool, do_polish: bool) -> OptimalSolution:
    track = problem.track
    if do_polish:
        pol = polish(problem, start.e, target_s)
        e, energy, time, its = pol.e, pol.energy_j, pol.time_s, pol.iterations
    else:
        e, energy, time, its = start.e, start.energy_j, start.time_s, 0
    bound, rounds = math.nan, 0
    if certify:
        lb = lower_bound(problem, seeds=[e], trip_time_s=target_s)
        bound, rounds = lb.energy_j, lb.rounds
    acc, mode = path_modes(track, e)
    sol = OptimalSolution(e=e, a_mps2=acc, mode=mode, energy_j=energy, time_s=time,
                          lower_bound_j=bound, multiplier_j_per_s=start.multiplier_j_per_s,
                          levels=levels, solves=solves, dp_energy_j=start.energy_j,
                          dp_time_s=start.time_s, polish_iterations=its, bound_rounds=rounds)
    return _with_message(problem, sol, target_s, certify)


def certified_gap(problem: PlanningProblem, value_j: float, bound_j: float,
                  electrical: ElectricalEnergy) -> float:
    """(value - bound) / bound for the traction work; for the objective "net", whose value
    may be near zero or negative, (value - bound) / the energy drawn."""
    if not problem.track.net:
        return value_j / bound_j - 1.0
    return (value_j - bound_j) / max(electrical.drawn_j, 1.0)


def _with_message(problem: PlanningProblem, sol: OptimalSolution, target_s: float,
                  certified: bool) -> OptimalSolution:
    parts = [f"DP over {sol.levels} E levels ({sol.solves} multipliers), "
             f"{sol.polish_iterations} polishing LPs"]
    short = target_s - sol.time_s
    if abs(short) > TIME_TOLERANCE_S:
        parts.append(f"running time {sol.time_s:.2f} s misses T_D = {target_s:g} s by "
                     f"{short:+.2f} s (more than {TIME_TOLERANCE_S:g} s): the polish stopped "
                     f"before the time constraint was reached")
    if certified:
        gap = certified_gap(problem, sol.energy_j, sol.lower_bound_j,
                            problem.track.electrical_energy(sol.e))
        of = " of the energy drawn" if problem.track.net else ""
        parts.append(f"certified gap {100 * gap:.3f} %{of} to the LP relaxation "
                     f"({sol.bound_rounds} cut rounds)")
        if gap > GAP_TARGET:
            parts.append(f"gap above the {100 * GAP_TARGET:g} % target: the relaxation's "
                         "envelope hulls and speed floors are loose here")
    return replace(sol, message="; ".join(parts))


def solve_optimal(problem: PlanningProblem, levels: int = 60, batch: int = 16,
                  certify: bool = True, polish_path: bool = True,
                  callback=None) -> OptimalSolution:
    """Energy optimum of `problem` on its grid (see module doc). `callback(pass, solves,
    energy_j)` is called after each DP pass. `certify=False` skips the bound (lower_bound_j
    NaN); `polish_path=False` returns the DP path itself."""
    _check_options(levels, batch)
    problem.check_trip_time()
    paths, solves = _dp_paths(problem, [problem.trip_time_s], levels, batch, callback)
    start = _best_start(problem.track, paths, problem.trip_time_s)
    return _solve_from(problem, start, problem.trip_time_s, levels, solves, certify,
                       polish_path)


@dataclass(frozen=True)
class EnergyTimeCurve:
    """Solved points of one section's energy-versus-running-time curve (increasing times)."""

    running_time_s: np.ndarray
    energy_j: np.ndarray
    lower_bound_j: np.ndarray    # certified at each point's own running time (NaN: skipped)
    trip_time_s: np.ndarray      # the trip time each point was solved for

    def lower_hull(self) -> "EnergyTimeCurve":
        """The points on the convex lower hull of (running time, energy)."""
        t, e = self.running_time_s, self.energy_j
        idx = lower_hull_indices(t, e)
        return EnergyTimeCurve(t[idx], e[idx], self.lower_bound_j[idx], self.trip_time_s[idx])


def solve_optimal_times(problem: PlanningProblem, trip_times_s, levels: int = 60,
                        batch: int = 16, certify: bool = True,
                        polish_path: bool = True) -> list[OptimalSolution]:
    """`solve_optimal` at each of `trip_times_s` (in their order; problem.trip_time_s is
    ignored): one DP grid and two sweeps shared by all of them, then a polish and a bound per
    time."""
    times = [float(t) for t in np.atleast_1d(trip_times_s)]
    if not times or not all(math.isfinite(t) for t in times):
        raise ParameterError("trip_times_s", trip_times_s, "one or more finite trip times",
                             "solve_optimal_times")
    _check_options(levels, batch)
    minimum = problem.track.minimum_running_time_s
    if min(times) < minimum:
        raise InfeasibleError(f"trip time {min(times):g} s is below the minimum running time "
                              f"{minimum:.2f} s of this section: choose trip times >= "
                              f"{minimum:.2f} s")
    paths, solves = _dp_paths(problem, times, levels, batch)
    return [_solve_from(problem, _best_start(problem.track, paths, t), t, levels, solves,
                        certify, polish_path) for t in times]


def _span_multipliers(pairs, shortest_s: float, longest_s: float,
                      count: int) -> np.ndarray | None:
    """`count` multipliers between the largest of (multiplier, running time) `pairs` that runs
    longer than `longest_s` and the smallest that runs shorter than `shortest_s`; None when
    the pairs do not bracket the span."""
    late = [lam for lam, t in pairs if t > longest_s]
    fast = [lam for lam, t in pairs if t < shortest_s]
    if not late or not fast or min(fast) <= max(late):
        return None
    return np.geomspace(max(late), min(fast), count + 2)[1:-1]


def curve_paths(problem: PlanningProblem, trip_times_s, levels: int = 60, batch: int = 16,
                known=()) -> list[OptimalSolution]:
    """DP paths (neither polished nor certified) over the span of running times
    `trip_times_s` covers, by running time: one sweep of `batch` multipliers between those
    whose paths bracket the span, taken from `known` (multiplier, running time) pairs when
    they bracket it, else from a first batch over six decades (its paths that bracket the
    span are returned too). Each is the grid model's optimum for its own running time up to
    the DP's resolution: points of the section's energy-time curve from one grid."""
    times = [float(t) for t in np.atleast_1d(trip_times_s)]
    if not times or not all(math.isfinite(t) for t in times):
        raise ParameterError("trip_times_s", trip_times_s, "one or more finite trip times",
                             "curve_paths")
    _check_options(levels, batch)
    track = problem.track
    shortest, longest = min(times), max(times)
    grid = dp.LevelGrid(problem, levels)
    lam = _span_multipliers(known, shortest, longest, batch)
    paths: list[dp.DpPath] = []
    solves = 0
    if lam is None:
        paths = dp.sweep(grid, _first_batch(track, float(np.median(times)), batch))
        solves = len(paths)
        pairs = [(p.multiplier_j_per_s, p.time_s) for p in paths]
        lam = _span_multipliers(pairs, shortest, longest, batch)
        late = [p for p in paths if p.time_s > longest and math.isfinite(p.time_s)]
        fast = [p for p in paths if p.time_s < shortest]
        paths = ([max(late, key=lambda p: p.multiplier_j_per_s)] if late else []) + (
            [min(fast, key=lambda p: p.multiplier_j_per_s)] if fast else [])
    if lam is not None:
        paths += dp.sweep(grid, lam)
        solves += len(lam)
    by_time = {round(p.time_s, 6): p for p in paths if math.isfinite(p.time_s)}
    return [_solve_from(problem, p, p.time_s, levels, solves, False, False)
            for _, p in sorted(by_time.items())]


def energy_time_curve(problem: PlanningProblem, trip_times_s, levels: int = 60,
                      batch: int = 12, certify: bool = True) -> EnergyTimeCurve:
    """Optimum and certified bound at each trip time (problem.trip_time_s is ignored): one
    DP sweep shared by all of them, then a polish and a bound per point."""
    times = sorted(float(t) for t in np.atleast_1d(trip_times_s))
    out = solve_optimal_times(problem, times, levels, batch, certify)
    return EnergyTimeCurve(np.array([s.time_s for s in out]), np.array([s.energy_j for s in out]),
                           np.array([s.lower_bound_j for s in out]), np.array(times))
