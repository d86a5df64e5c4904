"""Comfort plans by sequential LPs: the least energy under an average-jerk budget.

The average jerk of a run (Eq. 16, as `metrics.average_jerk_mps3` reads it) is the total
variation of the train's acceleration over T_D. The planning grid's cells have accelerations
a_k = (E_{k+1} - E_k) / ds, linear in E, but the train does not follow a step of them where
the line's resistance steps (a gradient section ends, a curve or tunnel starts): its traction
force follows its command through a lag, so at such a step the acceleration jumps by
-delta r_k (the change of the cell means of the line resistance's steps, per unit effective
mass; the linear change inside a vertical curve is no step, a lagged force follows it) and
only the force moves it on, to a_{k+1}. The variation the train has there is
|delta r_k| + |delta a_k + delta r_k|, at least |delta a_k| (the plan's), and equal to it
where the plan keeps the force across the step (coasting, full traction, or a regulated
force held on). `train_variation_mps2` is that measure over the path. A budget B on it,
sum_k j_k <= B - sum_k |delta r_k| with j_k >= |delta a_k + delta r_k|, is a set of linear
rows, and so is a peak bound on the force's rate, j_k <= J w_k, w_k the least time between
the two cells' centres in the trust region. Added to the polish's inner restrictions
(`polish.Restriction`), every LP solution is again a path of the grid model that meets T_D,
now within the budget and the peak jerk: the LP chooses where a plan holds its force across a
step and where it regulates.

Two stages, from the fastest profile under the service braking curve (the heuristics' cap,
`Track.service_curve_e`):
1. the LPs minimise the variation plus a large weight on the peak-jerk excess, until the
   variation is within the budget (or can fall no more: then no profile near this path meets
   the budget, and the least variation found is reported);
2. the LPs minimise the problem's objective (the traction work, or the net energy) within
   the budget and the peak jerk, as `polish` does.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from metro_ato.planning.api import PlanResult, plan_result
from metro_ato.planning.dynamic_program import path_totals
from metro_ato.planning.optimal import path_modes
from metro_ato.planning.polish import (
    LP_METHOD,
    MIN_RADIUS_MPS,
    SHRINK,
    START_RADIUS_MPS,
    Restriction,
    gain_scale,
)
from metro_ato.planning.problem import PlanningProblem, Track

COMFORT_METHOD = "comfort-lp"   # the method named in the plans of `comfort_plan`
EXCESS_WEIGHT = 1e3      # per m/s^2 of peak-jerk excess, against the variation's 1
MAX_ITERATIONS = 60
# The LPs meet their rows to the solver's tolerance (paths over the budget by up to 3e-7
# m/s^2 were measured), and a step over the budget is refused: they ask this much less.
LP_SLACK_MPS2 = 1e-6


@dataclass(frozen=True)
class ComfortPath:
    """A grid path that meets T_D within the peak jerk; `within_budget` when its variation
    (`train_variation_mps2` [m/s^2]) is within the budget asked for."""
    e: np.ndarray
    energy_j: float
    time_s: float
    variation_mps2: float
    within_budget: bool
    iterations: int


def _jerk_steps(e: np.ndarray, ds_m: float) -> tuple[np.ndarray, np.ndarray]:
    """|a_{k+1} - a_k| of the path E and the time between the two cells' centres."""
    v = np.sqrt(2.0 * np.maximum(e, 0.0))
    dt = 2.0 * ds_m / np.maximum(v[:-1] + v[1:], 1e-9)
    return np.abs(np.diff(np.diff(e) / ds_m)), 0.5 * (dt[:-1] + dt[1:])


def variation_mps2(e: np.ndarray, ds_m: float) -> float:
    """Total variation of the cells' accelerations of the path E (the plan's, Eq. 16)."""
    return float(np.sum(_jerk_steps(e, ds_m)[0]))


def resistance_steps_mps2(track: Track, e: np.ndarray) -> np.ndarray:
    """delta r_k between cells k and k + 1 of the line resistance's steps per unit effective
    mass (`Track.resistance_jumps`; tunnels' v^2 term at the path's cell speeds): zero where
    it changes continuously."""
    static, quad = track.resistance_jumps
    v2 = np.maximum(e[:-1] + e[1:], 0.0)   # (v_k^2 + v_k+1^2) / 2 per cell
    return np.diff(static + quad * v2)


def _force_steps(e: np.ndarray, ds_m: float, dr: np.ndarray) -> np.ndarray:
    """|delta a_k + delta r_k|: the force's part of the variation at each cell boundary."""
    return np.abs(np.diff(np.diff(e) / ds_m) + dr)


def variation_with_steps_mps2(e: np.ndarray, ds_m: float, dr: np.ndarray) -> float:
    """sum_k |delta r_k| + |delta a_k + delta r_k| of the path E on cells of `ds_m` with the
    resistance steps `dr` between them (module docstring)."""
    return float(np.sum(_force_steps(e, ds_m, dr)) + np.sum(np.abs(dr)))


def train_variation_mps2(track: Track, e: np.ndarray) -> float:
    """The variation of the acceleration a train whose force cannot step has on the path E
    (`variation_with_steps_mps2` with the track's `resistance_steps_mps2`)."""
    return variation_with_steps_mps2(e, track.ds_m, resistance_steps_mps2(track, e))


def train_average_jerk_mps3(problem: PlanningProblem, profile) -> float:
    """`train_variation_mps2` of a planned profile (read at the grid's nodes) over T_D."""
    track = problem.track
    v = np.interp(track.s_m, profile.s_m, profile.v_mps)
    return train_variation_mps2(track, 0.5 * v * v) / problem.trip_time_s


def peak_jerk_mps3(e: np.ndarray, ds_m: float) -> float:
    """Largest |a_{k+1} - a_k| over the time between the cells' centres, as
    `api.plan_result` reads a path's peak jerk."""
    step, width = _jerk_steps(e, ds_m)
    return float(np.max(step / width))


def _excess(track: Track, e: np.ndarray, peak_mps3: float) -> float:
    """Sum of the force steps' excess over the peak bound (`peak_mps3` times their time)."""
    width = _jerk_steps(e, track.ds_m)[1]
    force = _force_steps(e, track.ds_m, resistance_steps_mps2(track, e))
    return float(np.sum(np.maximum(force - peak_mps3 * width, 0.0)))


class _ComfortLP(Restriction):
    """The polish's restriction with the variation columns j_k and the peak-excess columns x_k."""

    def __init__(self, problem: PlanningProblem, trip_time_s: float, peak_mps3: float) -> None:
        super().__init__(problem, trip_time_s)
        self.peak_mps3 = peak_mps3
        self.top_v = np.minimum(self.top_v, np.sqrt(2.0 * self.track.service_curve_e))

    def solve_stage(self, e_c: np.ndarray, radius: float,
                    budget_mps2: float | None) -> np.ndarray | None:
        """Stage 1 (`budget_mps2` None): least variation + weighted excess; stage 2: least
        objective with the variation within the budget and no excess."""
        n, ds = self.n, self.ds
        rows, bounds = self.rows(e_c, radius)
        base = self.size
        ij, ix = base, base + n - 1
        size = base + 2 * (n - 1)
        k = np.arange(n - 1)
        inv = 1.0 / ds
        curvature = [(k + 2, inv), (k + 1, -2.0 * inv), (k, inv)]
        dr = resistance_steps_mps2(self.track, e_c)   # held at the trust region's centre
        rows.add(curvature + [(ij + k, -1.0)], -dr)
        rows.add([(c, -w) for c, w in curvature] + [(ij + k, -1.0)], dr)
        v_lo, v_hi = self.region(e_c, radius)
        dt_lo = 2.0 * ds / np.maximum(v_hi[:-1] + v_hi[1:], 1e-9)
        width_lo = 0.5 * (dt_lo[:-1] + dt_lo[1:])
        rows.add([(ij + k, 1.0), (ix + k, -1.0)], self.peak_mps3 * width_lo - LP_SLACK_MPS2)
        if budget_mps2 is None:
            cost = np.zeros(size)
            cost[ij:ix] = 1.0
            cost[ix:] = EXCESS_WEIGHT
            bounds += [(0.0, None)] * (2 * (n - 1))
        else:
            rows.add([(ij + k, 1.0)],
                     np.array([budget_mps2 - float(np.sum(np.abs(dr))) - LP_SLACK_MPS2]),
                     one_row=True)
            cost = self.objective(size)
            bounds += [(0.0, None)] * (n - 1) + [(0.0, 0.0)] * (n - 1)
        a_ub, b_ub = rows.matrix(size)
        keep = np.isfinite(b_ub)
        res = linprog(cost, A_ub=a_ub[keep], b_ub=b_ub[keep], bounds=bounds, method=LP_METHOD)
        if res.status != 0:
            return None
        e = np.array(res.x[:n + 1])
        e[0], e[-1] = e_c[0], e_c[-1]
        return np.maximum(e, 0.0)


def comfort_path(problem: PlanningProblem, budget_mps2: float, peak_mps3: float,
                 start_e: np.ndarray | None = None, tolerance: float = 2e-5) -> ComfortPath:
    """The grid path of least objective (traction work or net energy) meeting
    `problem.trip_time_s` with a variation within `budget_mps2` and a peak jerk within
    `peak_mps3` (module docstring), from `start_e` (a
    path under the service curve that meets T_D; default: the fastest one); where stage 1
    finds no path within the budget, its least-variation path (`within_budget` False)."""
    track, target = problem.track, problem.trip_time_s
    lp = _ComfortLP(problem, target, peak_mps3)
    if start_e is None:
        e = np.minimum(track.ceiling_e, track.service_curve_e)
        e[0], e[-1] = 0.5 * problem.start_speed_mps ** 2, 0.0
    else:
        e = np.minimum(np.asarray(start_e, dtype=float), track.service_curve_e)

    def score(path: np.ndarray) -> float:
        return train_variation_mps2(track, path) + EXCESS_WEIGHT * _excess(track, path,
                                                                            peak_mps3)

    def within(path: np.ndarray) -> bool:
        return (train_variation_mps2(track, path) <= budget_mps2
                and _excess(track, path, peak_mps3) <= 1e-9)

    radius, count, stalled = START_RADIUS_MPS, 0, 0
    value = score(e)
    while (count < MAX_ITERATIONS and radius >= MIN_RADIUS_MPS and stalled < 3
           and not within(e)):
        count += 1
        trial = lp.solve_stage(e, radius, None)
        if (trial is None or float(path_totals(track, trial)[1]) > target + 1e-6
                or score(trial) >= value - 1e-9):
            radius *= SHRINK
            stalled += 1
            continue
        e, value, stalled = trial, score(trial), 0
        radius = min(radius / SHRINK, START_RADIUS_MPS)
    energy, time = (float(x) for x in path_totals(track, e))
    if not within(e):
        return ComfortPath(e, energy, time, train_variation_mps2(track, e), False, count)
    radius, stalled = START_RADIUS_MPS, 0
    while count < 2 * MAX_ITERATIONS and radius >= MIN_RADIUS_MPS and stalled < 2:
        count += 1
        trial = lp.solve_stage(e, radius, budget_mps2)
        if trial is None:
            radius *= SHRINK
            stalled += 1
            continue
        t_energy, t_time = (float(x) for x in path_totals(track, trial))
        if (t_energy > energy or t_time > target + 1e-6
                or train_variation_mps2(track, trial) > budget_mps2 + 1e-9):
            radius *= SHRINK
            stalled += 1
            continue
        gain = (energy - t_energy) / gain_scale(track, energy)
        e, energy, time = trial, t_energy, t_time
        if gain < tolerance:
            radius *= SHRINK
            stalled += 1
        else:
            stalled = 0
    return ComfortPath(e, energy, time, train_variation_mps2(track, e), True, count)


def comfort_plan(problem: PlanningProblem) -> PlanResult | None:
    """The comfort path of `problem` as a plan of method COMFORT_METHOD: the budget is the free
    zone of its average-jerk term (f J_avg T_D, `Penalties`), the peak jerk the free zone of
    its peak term (f J_d); None where stage 1 finds no path within the budget."""
    pen = problem.penalties
    start = time.perf_counter()
    path = comfort_path(problem,
                        pen.comfort_free_fraction * pen.max_average_jerk_mps3 * problem.trip_time_s,
                        pen.comfort_free_fraction * pen.max_jerk_mps3)
    if not path.within_budget:
        return None
    a, mode = path_modes(problem.track, path.e)
    return plan_result(problem, COMFORT_METHOD, None, path.iterations, path.iterations,
                       f"sequential LPs within the average-jerk budget ({path.iterations})",
                       (), None, {"e": path.e, "a": a, "mode": mode},
                       time.perf_counter() - start)
