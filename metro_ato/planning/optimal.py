"""The energy optimum of the grid model for a trip time: dynamic programming over (s, E).

min sum_k F_k ds subject to the same cells, envelopes and speed cap as the heuristics, and
sum_k dt_k = T_D. The time constraint is priced by a Lagrange multiplier lambda [J/s]:
V_k(E) = min_a [ F(a) ds + lambda dt(a) + V_{k+1}(E + a ds) ], with E = v^2 / 2 on a fine grid
and V interpolated linearly between its levels. The actions are those Pontryagin's principle
leaves for this problem (no regenerative braking): full traction, speed holding (cruise),
coasting and full braking; every next state is clamped under the full-braking curve towards the
cap and the stop, which yields the partial braking or traction that rides a speed limit.

The policy is then driven forward from the true start state (no grid snapping), so the
returned profile is a feasible trajectory of the model; lambda is bisected until its running
time meets T_D, and the E grid is refined until the energy moves by less than `tolerance`.
The dual value V_0(E_0) - lambda T_D is weak duality only for the interpolated program (linear
interpolation of V can err either way), so it is kept as an estimate (`dual_value_j`); the
stated `lower_bound_j` is the certified bound of `bound.py`, a linear relaxation of the same
grid model that every feasible profile meeting T_D satisfies.
No jerk limit applies here: the optimum bounds the jerk-limited heuristics from below.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from metro_ato.errors import InfeasibleError, require
from metro_ato.planning.bound import lower_bound
from metro_ato.planning.problem import PlanningProblem, Track
from metro_ato.sim.modes import Mode

BIG = 1e30


@dataclass(frozen=True)
class OptimalSolution:
    e: np.ndarray            # (n+1,) v^2/2 along the profile
    a_mps2: np.ndarray       # (n,)
    mode: np.ndarray         # (n,)
    energy_j: float
    time_s: float
    lower_bound_j: float     # certified (bound.py)
    multiplier_j_per_s: float
    levels: int              # E levels of the final grid
    refinement_change: float  # relative energy change at the last refinement
    solves: int
    dual_value_j: float = math.nan   # the DP's dual estimate (not a certificate)
    bound_rounds: int = 0            # cutting-plane rounds of the certified bound


class _Stage:
    """Accelerations of the four actions at every E level of one grid point."""

    def __init__(self, track: Track, k: int, e: np.ndarray) -> None:
        v = np.sqrt(2.0 * np.maximum(e, 0.0))
        resist = track.resistance(k, v)
        a_tr = track.traction_accel(k, v)
        d_br = track.braking_decel(k, v)
        hold = np.where(a_tr >= 0.0, 0.0, a_tr)  # cannot hold: full traction instead
        self.a = np.stack([a_tr, hold, -resist, -d_br])
        self.resist = resist
        self.v = v


def _transition(track: Track, k: int, e: np.ndarray, stage: _Stage):
    ds = track.ds_m
    e_next = np.minimum(e + ds * stage.a, track.brake_curve_e[k + 1])
    e_next = np.maximum(e_next, 0.0)
    acc = (e_next - e) / ds
    energy = np.maximum(track.m_eff_kg * (acc + stage.resist), 0.0) * ds
    v_next = np.sqrt(2.0 * e_next)
    dt = 2.0 * ds / np.maximum(stage.v + v_next, 1e-9)
    return e_next, acc, energy, dt


def _backward(track: Track, levels: np.ndarray, stages: list[_Stage], lam: float,
              e_end: float) -> list[np.ndarray]:
    """V_k on levels[k] (each grid point has its own levels, from 0 to the braking curve, so
    the curve itself is a level and interpolation never mixes in infeasible states)."""
    n = track.n_cells
    values = [None] * (n + 1)
    for k in range(n - 1, -1, -1):
        e = levels[k]
        e_next, acc, energy, dt = _transition(track, k, e, stages[k])
        if k == n - 1:
            q = _last_cell(track, k, e, stages[k], lam, e_end)
            values[k] = q
            continue
        future = np.interp(e_next, levels[k + 1], values[k + 1])
        q = energy + lam * dt + future
        q = np.where(e_next <= 1e-12, BIG, q)  # stopping before the stop is not allowed
        values[k] = np.minimum(q.min(axis=0), BIG)
    return values


def _last_cell(track, k, e, stage, lam, e_end):
    """Exactly to the end speed in the last cell, when the envelopes allow it."""
    ds = track.ds_m
    acc = (e_end - e) / ds
    ok = (acc <= stage.a[0] + 1e-12) & (acc >= stage.a[3] - 1e-12)
    energy = np.maximum(track.m_eff_kg * (acc + stage.resist), 0.0) * ds
    dt = 2.0 * ds / np.maximum(stage.v + math.sqrt(2.0 * e_end), 1e-9)
    return np.where(ok, energy + lam * dt, BIG)


def _forward(track: Track, levels, values, lam: float, e0: float, e_end: float):
    n, ds = track.n_cells, track.ds_m
    e_path = np.empty(n + 1)
    acc_path = np.empty(n)
    mode = np.empty(n, dtype=np.int8)
    e = e0
    e_path[0] = e
    for k in range(n):
        stage = _Stage(track, k, np.array([e]))
        if k == n - 1:
            e_next = e_end
            acc = (e_next - e) / ds
        else:
            e_nexts, accs, energy, dt = _transition(track, k, np.array([e]), stage)
            q = (energy[:, 0] + lam * dt[:, 0]
                 + np.interp(e_nexts[:, 0], levels[k + 1], values[k + 1]))
            q = np.where(e_nexts[:, 0] <= 1e-12, BIG, q)
            j = int(np.argmin(q))
            e_next, acc = float(e_nexts[j, 0]), float(accs[j, 0])
        force = acc + float(stage.resist[0])
        mode[k] = (Mode.BRAKE if force < -1e-6 else Mode.COAST if force <= 1e-6
                   else Mode.TRACTION if acc > 1e-4 else Mode.CRUISE)
        acc_path[k] = acc
        e = e_next
        e_path[k + 1] = e
    v = np.sqrt(2.0 * np.maximum(e_path, 0.0))
    resist = track.resistance(np.arange(n), v[:-1])
    energy = float(np.sum(np.maximum(track.m_eff_kg * (acc_path + resist), 0.0)) * ds)
    time = float(np.sum(2.0 * ds / np.maximum(v[:-1] + v[1:], 1e-9)))
    return e_path, acc_path, mode, energy, time


def _solve_levels(problem: PlanningProblem, m_levels: int, time_tol_s: float,
                  max_solves: int, callback=None, done: int = 0):
    track = problem.track
    tops = np.maximum(track.brake_curve_e, 1e-9)
    levels = tops[:, None] * np.linspace(0.0, 1.0, m_levels)[None, :]
    e0 = 0.5 * problem.start_speed_mps ** 2
    e_end = 0.5 * problem.end_speed_mps ** 2
    stages = [_Stage(track, k, levels[k]) for k in range(track.n_cells)]
    target = problem.trip_time_s
    scale = track.energy_scale_j / max(target, 1.0)
    lo, hi = 0.0, None
    best = None
    solves = 0
    lam = scale
    while solves < max_solves:
        values = _backward(track, levels, stages, lam, e_end)
        path = _forward(track, levels, values, lam, e0, e_end)
        solves += 1
        t = path[4]
        if callback is not None:  # progress: (solve, solve, energy of this multiplier's path)
            callback(done + solves, done + solves, path[3])
        if t <= target:
            dual = float(np.interp(e0, levels[0], values[0])) - lam * target
            if best is None or path[3] < best[0][3] or t >= best[0][4]:
                best = (path, dual, lam)
            hi = lam
            if target - t <= time_tol_s:
                break
        else:
            lo = lam
        if hi is not None and hi - lo <= 1e-4 * hi:
            break  # the running time jumps here: the best feasible side is kept
        lam = 0.5 * (lo + hi) if hi is not None else 2.0 * lam
    if best is None:
        raise InfeasibleError(f"no profile on the grid meets {target:g} s")
    return best, solves, m_levels


def solve_optimal(problem: PlanningProblem, levels: int = 400, tolerance: float = 1e-3,
                  max_levels: int = 1600, time_tol_s: float = 0.05,
                  max_solves: int = 40, callback=None, certify: bool = True) -> OptimalSolution:
    """Energy optimum of `problem` on its grid, refined until converged (see module doc).
    `callback(solve, solve, energy_j)` is called after every multiplier tried. With
    `certify=False` the certified bound is skipped (lower_bound_j is then the dual estimate)."""
    require(isinstance(levels, int) and levels >= 50, "levels", levels, "an integer >= 50",
            "solve_optimal")
    problem.check_trip_time()
    (path, dual, lam), solves, m = _solve_levels(problem, levels, time_tol_s, max_solves,
                                                 callback)
    change = math.nan
    while 2 * m <= max_levels:
        (path2, dual2, lam2), more, m2 = _solve_levels(problem, 2 * m, time_tol_s, max_solves,
                                                       callback, solves)
        solves += more
        change = abs(path2[3] - path[3]) / path2[3]
        path, dual, lam, m = path2, dual2, lam2, m2
        if change < tolerance:
            break
    e, acc, mode, energy, time = path
    if certify:
        bound = lower_bound(problem, seeds=[e])
        certified, rounds = bound.energy_j, bound.rounds
    else:
        certified, rounds = dual, 0
    return OptimalSolution(e=e, a_mps2=acc, mode=mode, energy_j=energy, time_s=time,
                           lower_bound_j=certified, multiplier_j_per_s=lam,
                           levels=m, refinement_change=change, solves=solves,
                           dual_value_j=dual, bound_rounds=rounds)
