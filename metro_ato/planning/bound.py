"""A certified lower bound on the traction work of every feasible profile of the grid model.

The grid model (`problem.py`): states E_k = v_k^2 / 2 at the grid points, E_0 and E_n fixed
(start and end speed), in each cell a_k = (E_{k+1} - E_k) / ds with
-D_k(E_k) <= a_k <= A_k(E_k) (braking and traction envelopes), E_k <= cap_k, running time
sum_k t_k(E_k, E_{k+1}) <= T_D with t_k = 2 ds / (v_k + v_{k+1}), and the traction work
W = m ds sum_k max(a_k + R_k(E_k), 0) (Eq. 11-13). The DP (`optimal.py`) minimises W over it;
every heuristic's profile is a member of it too (its decoder clamps the same envelopes and caps).

This module relaxes the model into a linear program, so its optimum is <= W of every member:

1. The envelopes are replaced by larger concave functions of E: A_k and D_k by a few lines of
   the upper concave hull of their 0.01 m/s tables (read as functions of E; within a table step
   the interpolated value differs from the chord by far less than the margin of one table
   step that is added, which also covers the decoders' nearest-entry look-up). A concave
   upper bound h makes {E_{k+1} - E_k <= ds h(E_k)} a set of linear inequalities.
2. The resistance R_k is replaced by a smaller convex function (lines of the lower convex hull
   of its table, minus one table step). A Davis term r1 v is concave in E, so its hull is a
   chord; every cell also gets the valid inequality v_k >= 2 ds / t_k - v_{k+1}, with 2 ds / t
   bounded from below by tangents of the convex 1/t and v_{k+1} from above by tangents of the
   concave sqrt(2 E): both keep every member feasible and recover most of the r1 v term.
3. t_k is convex in (E_k, E_{k+1}) (1 / (a concave positive function)), so t_k >= every
   tangent plane; the LP carries tau_k >= a set of tangent planes and sum tau_k <= T_D. The
   planes are added by Kelley's cutting-plane method at the LP solution until the time
   relaxation is tight to `time_tol_s`; the bound is valid after every round.

The true profile of any member is a feasible point of the LP (tau_k = t_k), with an objective
<= its W, so the LP optimum (scipy's HiGHS) is a lower bound of the grid model's optimum at
T_D, hence of every profile planned on this grid that meets T_D. It bounds the grid model (the
model every method plans on), not the continuous-time train: the grid's held-force cells are
part of the model being bounded. HiGHS solves to a relative tolerance of about 1e-9, so the
value is lowered by `SAFETY` = 1e-6 of itself before it is returned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import coo_matrix

from metro_ato.errors import InfeasibleError
from metro_ato.planning.problem import TABLE_STEP_MPS, PlanningProblem, Track

SAFETY = 1e-6
MAX_LINES = 24
E_FLOOR = 1e-4     # tangent points are kept off E = 0, where dt/dE is unbounded


@dataclass(frozen=True)
class LowerBound:
    energy_j: float       # the certified bound
    rounds: int           # cutting-plane rounds
    time_slack_s: float   # sum_k t_k(E*) - sum_k tau_k at the LP solution (>= 0)
    e: np.ndarray         # E_k of the LP solution (not a profile: it is the relaxation's)


def _hull(x: np.ndarray, y: np.ndarray, upper: bool) -> np.ndarray:
    """Indices of the upper concave (or lower convex) hull of the points, x increasing."""
    sign = 1.0 if upper else -1.0
    out: list[int] = []
    for i in range(len(x)):
        while len(out) >= 2:
            a, b = out[-2], out[-1]
            cross = (y[b] - y[a]) * (x[i] - x[a]) - (y[i] - y[a]) * (x[b] - x[a])
            if sign * cross <= 0.0:
                out.pop()
            else:
                break
        out.append(i)
    return np.array(out)


def _lines(x: np.ndarray, y: np.ndarray, upper: bool) -> tuple[np.ndarray, np.ndarray]:
    """(intercept, slope) of up to MAX_LINES edges of the hull. For the upper hull any subset
    of edge lines has a minimum >= the hull; for the lower hull a maximum <= the hull."""
    idx = _hull(x, y, upper)
    if len(idx) == 1:
        return np.array([y[idx[0]]]), np.array([0.0])
    x0, x1, y0, y1 = x[idx[:-1]], x[idx[1:]], y[idx[:-1]], y[idx[1:]]
    slope = (y1 - y0) / (x1 - x0)
    intercept = y0 - slope * x0
    if len(slope) > MAX_LINES:
        keep = np.unique(np.round(np.linspace(0, len(slope) - 1, MAX_LINES)).astype(int))
        slope, intercept = slope[keep], intercept[keep]
    return intercept, slope


def _neighbours(tab: np.ndarray, pick) -> np.ndarray:
    """Each entry replaced by the max (min) of itself and its neighbours. Between two table
    speeds every look-up (interpolated, or the nearest entry as the decoder reads it) lies
    between the two entries, so the line through the replaced values bounds it on the whole
    step; a hull of these points is a bound everywhere."""
    out = tab.copy()
    out[1:] = pick(out[1:], tab[:-1])
    out[:-1] = pick(out[:-1], tab[1:])
    return out


class _Relaxation:
    """The LP data of one problem, per unit effective mass (E and work in J/kg)."""

    def __init__(self, problem: PlanningProblem) -> None:
        track: Track = problem.track
        self.track, self.problem = track, problem
        self.n, self.ds = track.n_cells, track.ds_m
        self.cap_e = 0.5 * track.cap_mps ** 2
        top = float(np.max(track.cap_mps)) + 2 * TABLE_STEP_MPS
        m = min(int(math.ceil(top / TABLE_STEP_MPS)) + 1, len(track.trac_tab))
        speeds = np.arange(m) * TABLE_STEP_MPS
        e_tab = 0.5 * speeds ** 2
        trac = track.trac_tab[:m]
        davis = track.davis_tab[:m]
        brake = np.maximum(track.brake_tab[:m], davis)
        self.r1 = max(float(problem.vehicle.davis.r1_n_per_mps) / track.m_eff_kg, 0.0)
        rest = davis - self.r1 * speeds            # the Davis terms convex in E
        self.trac_lines = _lines(e_tab, _neighbours(trac, np.maximum), upper=True)
        self.brake_lines = _lines(e_tab, _neighbours(brake, np.maximum), upper=True)
        self.res_lines = _lines(e_tab, _neighbours(davis, np.minimum), upper=False)
        self.rest_lines = _lines(e_tab, _neighbours(rest, np.minimum), upper=False)
        # The v^2 line term (curves, tunnels) at its extremes over the speed range.
        quad = track.quad[:-1] * top ** 2
        self.static = track.static[:-1]
        self.quad_hi = np.maximum(quad, 0.0)
        self.quad_lo = np.minimum(quad, 0.0)
        self.a_max, self.d_max = track.a_max, track.d_max
        self.davis_max = float(np.max(davis))
        n = self.n
        self.ie, self.iw, self.it = 0, n + 1, 2 * n + 1
        self.nv = 3 * n + 1
        self._base = self._static_rows()

    def _static_rows(self):
        n, ds = self.n, self.ds
        k = np.arange(n)
        rows = _Rows()
        stat_lo = self.static + self.quad_lo      # R and A: the smallest line term
        stat_hi = self.static + self.quad_hi      # D: the largest
        # Traction: E_{k+1} - E_k <= ds (c + s E_k - static_k), and <= ds a_max.
        for c, s in zip(*self.trac_lines):
            rows.add([(k + 1, 1.0), (k, -1.0 - ds * s)], ds * (c - stat_lo))
        if self.a_max is not None:
            rows.add([(k + 1, 1.0), (k, -1.0)], np.full(n, ds * self.a_max))
        # Braking: E_k - E_{k+1} <= ds D_k(E_k), D_k <= line + static_k (each line) and,
        # with a deceleration limit, D_k <= max(d_max, davis_max + static_k).
        for c, s in zip(*self.brake_lines):
            rows.add([(k, 1.0 - ds * s), (k + 1, -1.0)], ds * (c + stat_hi))
        if self.d_max is not None:
            rows.add([(k, 1.0), (k + 1, -1.0)],
                     ds * np.maximum(self.d_max, self.davis_max + stat_hi))
        # Work: w_k >= E_{k+1} - E_k + ds (R_lo(E_k) + static_k) (and w_k >= 0: bounds).
        for c, s in zip(*self.res_lines):
            rows.add([(k + 1, 1.0), (k, -1.0 + ds * s), (self.iw + k, -1.0)],
                     -ds * (c + stat_lo))
        # Time: sum_k tau_k <= T_D.
        rows.add([(self.it + k, 1.0)], np.array([self.problem.trip_time_s]), one_row=True)
        return rows

    def _cut_rows(self, a: np.ndarray, b: np.ndarray) -> "_Rows":
        """Tangent planes of t_k at (E_k, E_{k+1}) = (a, b), and the r1 v_k inequality."""
        n, ds = self.n, self.ds
        k = np.arange(n)
        rows = _Rows()
        # E_0 and E_n are fixed: their cells get the tangent of t in the free end only.
        p = self.problem
        a, b = np.maximum(a, E_FLOOR), np.maximum(b, E_FLOOR)
        a[0], b[-1] = 0.5 * p.start_speed_mps ** 2, 0.5 * p.end_speed_mps ** 2
        va, vb = np.sqrt(2.0 * a), np.sqrt(2.0 * b)
        t0 = 2.0 * ds / (va + vb)
        g = -2.0 * ds / (va + vb) ** 2            # dt/dv_k = dt/dv_{k+1}; dv/dE = 1 / v
        ga, gb = g / np.maximum(va, 1e-12), g / np.maximum(vb, 1e-12)
        ga[0], gb[-1] = 0.0, 0.0
        # t0 + ga (E_k - a) + gb (E_{k+1} - b) <= tau_k
        rows.add([(k, ga), (k + 1, gb), (self.it + k, -1.0)], ga * a + gb * b - t0)
        if self.r1 > 0.0:
            # v_k = 2 ds / t_k - v_{k+1} >= 2 ds / tau_k - v_{k+1}
            #     >= q0 + q1 (tau_k - t0) - (vb + (E_{k+1} - b) / vb)
            # (tangent of the convex 2 ds / tau below it, of the concave sqrt(2 E) above it);
            # then w_k >= E_{k+1} - E_k + ds (rest(E_k) + static_k + r1 v_k).
            q0, q1 = 2.0 * ds / t0, -2.0 * ds / t0 ** 2
            c, s = self.rest_lines
            j = np.argmax(c[None, :] + s[None, :] * a[:, None], axis=1)
            ci, si = c[j], s[j]
            r1 = self.r1
            rows.add([(k + 1, 1.0 - ds * r1 / vb), (k, -1.0 + ds * si),
                      (self.it + k, ds * r1 * q1), (self.iw + k, -1.0)],
                     -ds * (ci + self.static + self.quad_lo)
                     - ds * r1 * (q0 - q1 * t0 - vb + b / vb))
        return rows

    def solve(self, seeds: list[np.ndarray], time_tol_s: float, max_rounds: int) -> LowerBound:
        n, p = self.n, self.problem
        rows = _Rows.join([self._base] + [self._cut_rows(e[:-1], e[1:]) for e in seeds])
        bounds = [(0.0, float(ce)) for ce in self.cap_e]
        bounds[0] = (0.5 * p.start_speed_mps ** 2,) * 2
        bounds[n] = (0.5 * p.end_speed_mps ** 2,) * 2
        bounds += [(0.0, None)] * (2 * n)
        cost = np.zeros(self.nv)
        cost[self.iw:self.it] = 1.0
        rounds = 0
        while True:
            rounds += 1
            a_ub, b_ub = rows.matrix(self.nv)
            res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
            if res.status != 0:
                raise InfeasibleError(f"the relaxation at the trip time {p.trip_time_s:g} s "
                                      f"has no solution: {res.message}")
            e = res.x[:n + 1]
            slack = float(np.sum(self._time(e[:-1], e[1:])) - np.sum(res.x[self.it:]))
            if slack <= time_tol_s or rounds >= max_rounds:
                break
            rows = _Rows.join([rows, self._cut_rows(e[:-1], e[1:])])
        value = float(res.fun) * self.track.m_eff_kg
        return LowerBound(value * (1.0 - SAFETY), rounds, max(slack, 0.0), e)

    def _time(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        v = np.sqrt(2.0 * np.maximum(a, 0.0)) + np.sqrt(2.0 * np.maximum(b, 0.0))
        return 2.0 * self.ds / np.maximum(v, 1e-12)


class _Rows:
    """Inequality rows A x <= b in coordinate form; each `add` appends a block of rows."""

    def __init__(self) -> None:
        self.r, self.c, self.v, self.b = [], [], [], []
        self.count = 0

    def add(self, entries, rhs: np.ndarray, one_row: bool = False) -> None:
        rhs = np.atleast_1d(np.asarray(rhs, dtype=float))
        size = len(rhs)
        for col, val in entries:
            col = np.asarray(col)
            idx = (np.zeros(len(col), dtype=np.int64) if one_row else np.arange(size)) + self.count
            self.r.append(idx)
            self.c.append(col)
            self.v.append(np.broadcast_to(np.asarray(val, dtype=float), col.shape))
        self.b.append(rhs)
        self.count += size

    @classmethod
    def join(cls, parts: list["_Rows"]) -> "_Rows":
        out = cls()
        for part in parts:
            out.r += [r + out.count for r in part.r]
            out.c += part.c
            out.v += part.v
            out.b += part.b
            out.count += part.count
        return out

    def matrix(self, nv: int):
        a = coo_matrix((np.concatenate(self.v), (np.concatenate(self.r), np.concatenate(self.c))),
                       shape=(self.count, nv)).tocsr()
        return a, np.concatenate(self.b)


def lower_bound(problem: PlanningProblem, seeds: list[np.ndarray] | None = None,
                time_tol_s: float = 1e-3, max_rounds: int = 60) -> LowerBound:
    """Certified lower bound on the traction work of every profile of the grid model that
    meets `problem.trip_time_s` (see module doc). `seeds`: E profiles (n+1,) at which the
    first time tangents are placed (for example the DP's profile); the ceiling is always one."""
    relax = _Relaxation(problem)
    track = problem.track
    start = [np.maximum(track.ceiling_e, E_FLOOR)]
    for e in seeds or []:
        start += [np.asarray(e, dtype=float) * f for f in (0.9, 1.0, 1.1)]
    return relax.solve(start, time_tol_s, max_rounds)
