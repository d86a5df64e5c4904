"""A certified lower bound on the traction work (or the net electrical energy) of every
feasible profile of the grid model.

The grid model (`problem.py`): states E_k = v_k^2 / 2 at the grid points, E_0 and E_n fixed
(start and end speed), in each cell a_k = (E_{k+1} - E_k) / ds with
-D_k(E_k) <= a_k <= A_k(E_k) (braking and traction envelopes), E_k <= cap_k, running time
sum_k t_k(E_k, E_{k+1}) <= T_D with t_k = 2 ds / (v_k + v_{k+1}), and the traction work
W = m ds sum_k max(a_k + (R_k(E_k) + R_k(E_{k+1})) / 2, 0) (Eq. 11-13, the resistance averaged
over the cell). The exact method (`optimal.py`) minimises W
over it; every heuristic's profile is a member of it too (its decoder clamps the same envelopes
and caps).

This module relaxes the model into a linear program whose optimum is <= W of every member:

1. Speed bounds: floor_k <= E_k <= ceil_k for every member (`_Relaxation.speed_bounds`): the
   ceiling is the pointwise largest E the relaxed envelopes allow; a floor e holds when even the
   largest profile through a cap e at point k takes longer than T_D (bisected per point).
2. The envelopes A_k, D_k are replaced by larger concave functions of E: lines of the upper
   concave hull, over [floor_k, ceil_k], of their 0.01 m/s tables read as functions of E, each
   entry raised to the max of itself and its neighbours (so the lines bound every look-up
   between two table speeds, interpolated or nearest-entry as the decoders read it). Concave
   upper bounds make the envelope constraints linear inequalities.
3. Power: w_k <= rho_k P_k tau_k, the traction work of a cell bounded by its time
   (`_Relaxation._power_rows`); above the corner speed the traction envelope is convex in E and
   its hull alone would allow much faster acceleration.
4. The resistance R_k at both ends of a cell is replaced by a smaller convex function
   (lower-hull lines of the neighbour minima over each end's span). A Davis term r1 v is
   concave in E, so its hull is a chord; every cell also gets
   r1 (v_k + v_{k+1}) / 2 = r1 ds / t_k >= r1 times a tangent of the convex ds / tau.
5. t_k is convex in (E_k, E_{k+1}) (1 / (a concave positive function)), so t_k >= each of its
   tangent planes; the LP carries tau_k >= a set of tangent planes and sum tau_k <= T_D. The
   planes are placed at the seeds and added at the LP solution (Kelley's cutting planes) until
   the relaxation is tight to `time_tol_s` (or the next round could gain less than GAIN_TOL of
   the bound); the bound is valid after every round.

With the objective "net" the bound is of the net electrical energy: a column z_k per cell
at least each piece of the convex cell cost max(f / eta_t, r eta_b f, -r eta_b F_e) ds
(`_Relaxation._regen_rows`), objective sum z_k + P_aux tau_k / m.

Any member, with tau_k = t_k and w_k its cell work, is a feasible point of the LP with an
objective <= its W (`_Relaxation.violation` checks this for a given profile), so the LP optimum
(scipy's HiGHS, interior point with crossover) is a lower bound of every profile planned on this grid that meets T_D. It bounds
the grid model (the model every method plans on), not the continuous-time train: the grid's
held-force cells are part of the model being bounded. HiGHS solves to a relative tolerance of
about 1e-9, so the value is lowered by `SAFETY` = 1e-6 of itself before it is returned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

from metro_ato.errors import InfeasibleError
from metro_ato.planning.lp_rows import Rows
from metro_ato.planning.problem import TABLE_STEP_MPS, PlanningProblem, Track

SAFETY = 1e-6
MAX_LINES = 24
E_FLOOR = 1e-4     # tangent points are kept off E = 0, where dt/dE is unbounded
COARSE_EVERY = 1   # table entries per hull point
FLOOR_BISECTIONS = 10  # halvings of the speed range of each per-point floor
SPAN_LEVELS = 128  # speeds at which hull spans may end
THIN_TOL = 1e-4    # [m/s^2] a hull edge is dropped when its neighbours stay this close
GAIN_TOL = 1e-4    # cut rounds stop when the next could gain less than this share
QHULL_AFTER_ROUNDS = 8   # `_hull` rounds before the candidates are thinned by Qhull
LP_METHOD = "highs-ipm"   # (with crossover) about twice as fast as simplex on these LPs


@dataclass(frozen=True)
class LowerBound:
    """A certified lower bound on the energy of any feasible profile, and its LP solution."""
    energy_j: float       # the certified bound
    rounds: int           # cutting-plane rounds
    time_slack_s: float   # sum_k t_k(E*) - sum_k tau_k at the LP solution (>= 0)
    e: np.ndarray         # E_k of the LP solution (not a profile: it is the relaxation's)


def _hull(x: np.ndarray, y: np.ndarray, upper: bool) -> np.ndarray:
    """Indices (x increasing) of the upper concave or lower convex hull of the points, x
    strictly increasing. A point on or below (above) the segment of its two neighbours is not
    a vertex, so all such points are dropped at once, until none is left (after
    QHULL_AFTER_ROUNDS rounds from the candidates of `_hull_candidates`)."""
    # Scale both axes to [0, 1]: the hull is invariant, the tolerance is not.
    xs = (x - x[0]) / max(float(x[-1] - x[0]), 1e-300)
    ys = (y - y.min()) / max(float(np.ptp(y)), 1e-300)
    if not upper:
        ys = -ys
    idx = np.arange(len(x))
    rounds = 0
    while len(idx) >= 3:
        rounds += 1
        if rounds == QHULL_AFTER_ROUNDS:
            idx = idx[_hull_candidates(xs[idx], ys[idx])]
        a, b, c = idx[:-2], idx[1:-1], idx[2:]
        cross = (xs[b] - xs[a]) * (ys[c] - ys[a]) - (ys[b] - ys[a]) * (xs[c] - xs[a])
        drop = cross >= -1e-15
        if not drop.any():
            break
        keep = np.ones(len(idx), dtype=bool)
        keep[1:-1] = ~drop
        idx = idx[keep]
    return idx


def _hull_candidates(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Indices that include every vertex of the upper hull: the ends and the vertices of the
    points' convex hull (Qhull), so the dropping rounds of `_hull` go on from few points where
    a table has a convex stretch (which they would otherwise eat one point per round); every
    index where Qhull cannot tell (collinear or too few points)."""
    every = np.arange(len(xs))
    if len(xs) < 4:
        return every
    try:
        hull = ConvexHull(np.column_stack([xs, ys]))
    except QhullError:
        return every
    return np.unique(np.concatenate([[0, len(xs) - 1], hull.vertices]))


def _hull_check(x: np.ndarray, y: np.ndarray, idx: np.ndarray, upper: bool) -> bool:
    """True when the chain through idx lies above (below) every point."""
    line = np.interp(x, x[idx], y[idx])
    tol = 1e-12 * max(1.0, float(np.max(np.abs(y))))
    return bool(np.all(line >= y - tol)) if upper else bool(np.all(line <= y + tol))


def _lines(x: np.ndarray, y: np.ndarray, upper: bool) -> tuple[np.ndarray, np.ndarray]:
    """(intercept, slope) of up to MAX_LINES edges of the hull. For the upper hull any subset
    of edge lines has a minimum >= the hull; for the lower hull a maximum <= the hull."""
    idx = _hull(x, y, upper)
    if not _hull_check(x, y, idx, upper):
        # Nearly collinear points: the chord of the ends, shifted to clear every point.
        idx = np.array([0, len(x) - 1])
        line = np.interp(x, x[idx], y[idx])
        shift = np.max(y - line) if upper else np.min(y - line)
        y = y.copy()
        y[idx] += shift
    if len(idx) == 1:
        return np.array([y[idx[0]]]), np.array([0.0])
    x0, x1, y0, y1 = x[idx[:-1]], x[idx[1:]], y[idx[:-1]], y[idx[1:]]
    slope = (y1 - y0) / (x1 - x0)
    intercept = y0 - slope * x0
    keep = _thin(x[idx], y[idx], intercept, slope, upper)
    slope, intercept = slope[keep], intercept[keep]
    if len(slope) > MAX_LINES:
        keep = np.unique(np.round(np.linspace(0, len(slope) - 1, MAX_LINES)).astype(int))
        slope, intercept = slope[keep], intercept[keep]
    return intercept, slope


def _thin(xv: np.ndarray, yv: np.ndarray, intercept: np.ndarray, slope: np.ndarray,
          upper: bool) -> np.ndarray:
    """Edges to keep. Any subset of the edge lines keeps the envelope on the safe side, so
    the choice only trades tightness for rows: in each pass every other interior edge is
    dropped where the lines of its kept neighbours stay within THIN_TOL of the hull at the
    edge's two vertices."""
    sign = 1.0 if upper else -1.0
    keep = np.arange(len(slope))
    idle, parity = 0, 0
    while len(keep) >= 3 and idle < 2:
        parity = 1 - parity
        j = np.arange(1 + parity, len(keep) - 1, 2)
        if j.size == 0:
            idle += 1
            continue
        prev, cur, nxt = keep[j - 1], keep[j], keep[j + 1]
        worst = np.zeros(len(j))
        for vertex in (cur, cur + 1):
            xs = xv[vertex]
            a = intercept[prev] + slope[prev] * xs
            b = intercept[nxt] + slope[nxt] * xs
            env = np.minimum(a, b) if upper else np.maximum(a, b)
            worst = np.maximum(worst, sign * (env - yv[vertex]))
        drop = np.zeros(len(keep), dtype=bool)
        drop[j] = worst <= THIN_TOL
        idle = 0 if drop.any() else idle + 1
        keep = keep[~drop]
    return keep


def _coarse(tab: np.ndarray, pick, every: int) -> tuple[np.ndarray, np.ndarray]:
    """Every `every`-th table index with the max (min) of the table over both adjacent
    windows (and one entry beyond): the line between two such points bounds every look-up
    between their speeds (interpolated, or the nearest entry as the decoder reads it)."""
    idx = np.unique(np.append(np.arange(0, len(tab), every), len(tab) - 1))
    ext = np.concatenate([[tab[0]], tab, [tab[-1]]])
    out = np.empty(len(idx))
    for j, i in enumerate(idx):
        lo = idx[j - 1] if j > 0 else i
        hi = idx[j + 1] if j + 1 < len(idx) else i
        out[j] = pick.reduce(ext[lo:hi + 3])  # ext is shifted by one: table lo-1 .. hi+1
    return idx, out


class _Envelopes:
    """Hull lines of the force tables over E >= a floor (per unit effective mass)."""

    def __init__(self, problem: PlanningProblem, top_mps: float) -> None:
        track = problem.track
        m = min(int(math.ceil(top_mps / TABLE_STEP_MPS)) + 1, len(track.trac_tab))
        speeds = np.arange(m) * TABLE_STEP_MPS
        davis = track.davis_tab[:m]
        self.r1 = max(float(problem.vehicle.davis.r1_n_per_mps) / track.m_eff_kg, 0.0)
        tables = {"trac": (track.trac_tab[:m], np.maximum, True),
                  "brake": (np.maximum(track.brake_tab[:m], davis), np.maximum, True),
                  "res": (davis, np.minimum, False),
                  "rest": (davis - self.r1 * speeds, np.minimum, False),   # convex in E
                  "regen": (track.regen_tab[:m], np.maximum, True)}
        self.points = {}
        for name, (tab, pick, upper) in tables.items():
            idx, y = _coarse(tab, pick, COARSE_EVERY)
            self.points[name] = (0.5 * speeds[idx] ** 2, y, upper)
        self.davis_max = float(np.max(davis))
        self._cache: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}

    def span(self, name: str, floor_e: float, ceil_e: float) -> tuple[int, int]:
        """Points from the last one <= floor_e to the first one >= ceil_e."""
        x = self.points[name][0]
        first = max(int(np.searchsorted(x, floor_e, side="right")) - 1, 0)
        last = min(int(np.searchsorted(x, ceil_e, side="left")), len(x) - 1)
        return first, max(last, first)

    def lines(self, name: str, floor_e: float = 0.0,
              ceil_e: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Lines valid for every E in [floor_e, ceil_e] (hull of the points of `span`)."""
        first, last = self.span(name, floor_e, ceil_e)
        key = (name, first, last)
        if key not in self._cache:
            x, y, upper = self.points[name]
            self._cache[key] = _lines(x[first:last + 1], y[first:last + 1], upper)
        return self._cache[key]


def _distinct(slopes: np.ndarray):
    """(j, cells) for each line column j: the cells whose j-th line is not a repeat of their
    (j-1)-th (`_per_cell` pads cells with fewer lines by repeating the last one)."""
    yield 0, np.ones(slopes.shape[0], dtype=bool)
    for j in range(1, slopes.shape[1]):
        mask = slopes[:, j] != slopes[:, j - 1]
        if mask.any():
            yield j, mask


class _Relaxation:
    """The LP of one problem, per unit effective mass (E and work in J/kg)."""

    def __init__(self, problem: PlanningProblem, trip_time_s: float | None = None) -> None:
        track: Track = problem.track
        self.trip_time_s = problem.trip_time_s if trip_time_s is None else float(trip_time_s)
        self.track, self.problem = track, problem
        self.n, self.ds = track.n_cells, track.ds_m
        n = self.n
        self.cap_e = 0.5 * track.cap_mps ** 2
        self.e_start = 0.5 * problem.start_speed_mps ** 2
        self.e_end = 0.5 * problem.end_speed_mps ** 2
        top = float(np.max(track.cap_mps)) + 2 * TABLE_STEP_MPS
        self.env = _Envelopes(problem, top)
        self.r1 = self.env.r1
        # The v^2 line term (curves, tunnels) at its extremes over the speed range.
        quad = track.quad[:-1] * top ** 2
        self.stat_lo = track.static[:-1] + np.minimum(quad, 0.0)   # for A and R
        self.stat_hi = track.static[:-1] + np.maximum(quad, 0.0)   # for D
        self.a_max, self.d_max = track.a_max, track.d_max
        self.ie, self.iw, self.it = 0, n + 1, 2 * n + 1
        self.net = track.net
        self.ig = 3 * n + 1   # objective "net": the cell costs z_k follow tau_k
        self.nv = 3 * n + 1 + (n if self.net else 0)
        self.floor_e = np.zeros(n + 1)
        self.ceil_e = self.cap_e.copy()

    # ---------------------------------------------------------------- speed floors
    def _steps(self):
        """Forward bound phi_k(E) >= E_{k+1} and backward bound psi_k(E_{k+1}) >= E_k of the
        relaxed envelopes (valid for every E >= 0), as vectorised functions."""
        ds = self.ds
        tc, ts = self.env.lines("trac", 0.0)
        bc, bs = self.env.lines("brake", 0.0)
        if np.any(1.0 + ds * ts <= 0.0) or np.any(1.0 - ds * bs <= 0.0):
            return None
        a_max = np.inf if self.a_max is None else self.a_max
        const = (None if self.d_max is None
                 else np.maximum(self.d_max, self.env.davis_max + self.stat_hi))

        def phi(k, e):
            out = e + ds * a_max
            for c, s in zip(tc, ts):
                out = np.minimum(out, e * (1.0 + ds * s) + ds * (c - self.stat_lo[k]))
            return out

        def psi(k, b):
            out = np.full(np.shape(b), np.inf) if const is None else b + ds * const[k]
            for c, s in zip(bc, bs):
                out = np.minimum(out, (b + ds * (c + self.stat_hi[k])) / (1.0 - ds * s))
            return out
        return phi, psi

    def speed_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """floor_k <= E_k <= ceil_k for every member.

        ceil: the pointwise largest E that the relaxed envelopes allow (forward from the
        start, backward from the stop). floor: with E_k <= e at one point k, that largest E
        (now also through the cap e at k) takes longer than T_D when e < floor_k; since t_k
        decreases in both of its speeds, it is a lower bound of every such member's time.
        The largest such e is bisected per point (FLOOR_BISECTIONS halvings of the speed)."""
        n = self.n
        floor = np.zeros(n + 1)
        floor[0], floor[-1] = self.e_start, self.e_end
        steps = self._steps()
        if steps is None:
            return floor, self.cap_e.copy()
        phi, psi = steps
        fwd, bwd = np.empty(n + 1), np.empty(n + 1)
        fwd[0], bwd[n] = self.e_start, self.e_end
        for j in range(n):
            fwd[j + 1] = min(float(phi(j, fwd[j])), self.cap_e[j + 1])
        for j in range(n - 1, -1, -1):
            bwd[j] = min(float(psi(j, bwd[j + 1])), self.cap_e[j])
        ceil = np.minimum(np.minimum(fwd, bwd), self.cap_e)
        slack = self.trip_time_s * (1.0 + 1e-9) - float(np.sum(self._time(ceil[:-1], ceil[1:])))
        points = np.arange(1, n)
        lo = np.zeros(n - 1)
        hi = np.sqrt(2.0 * ceil[1:-1])
        for _ in range(FLOOR_BISECTIONS):
            mid = 0.5 * (lo + hi)
            slow = self._extra_time(points, 0.5 * mid * mid, fwd, bwd, ceil, phi, psi,
                                    slack) > slack
            lo, hi = np.where(slow, mid, lo), np.where(slow, hi, mid)
        floor[1:-1] = 0.5 * lo * lo
        return np.minimum(floor, ceil), ceil

    def _extra_time(self, points, e, fwd, bwd, ceil, phi, psi, stop_at: float) -> np.ndarray:
        """Time above the ceiling's of the largest relaxed profile capped at e_i at point k_i
        (vectorised over the points; a sum stops growing once it exceeds `stop_at`)."""
        n = self.n
        cap = np.minimum(ceil[points], e)
        extra = np.zeros(len(points))
        for direction in (1, -1):
            idx = np.arange(len(points))
            at, cur, low = points.copy(), cap.copy(), cap.copy()
            while idx.size:
                if direction == 1:
                    nxt = np.minimum(phi(at, cur), self.cap_e[at + 1])
                    low_next = np.minimum(nxt, bwd[at + 1])
                    extra[idx] += (self._time(low, low_next)
                                   - self._time(ceil[at], ceil[at + 1]))
                    merged = nxt >= fwd[at + 1] * (1.0 - 1e-12)
                    at = at + 1
                    done = merged | (at >= n)
                else:
                    nxt = np.minimum(psi(at - 1, cur), self.cap_e[at - 1])
                    low_next = np.minimum(nxt, fwd[at - 1])
                    extra[idx] += (self._time(low_next, low)
                                   - self._time(ceil[at - 1], ceil[at]))
                    merged = nxt >= bwd[at - 1] * (1.0 - 1e-12)
                    at = at - 1
                    done = merged | (at <= 0)
                done |= extra[idx] > stop_at
                keep = ~done
                idx, at, cur, low = idx[keep], at[keep], nxt[keep], low_next[keep]
        return extra

    # ---------------------------------------------------------------- LP rows
    def _per_cell(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(n, L) intercepts and slopes: the lines of cell k hold on [floor_k, ceil_k], where
        every member's E_k lies (cells with fewer lines repeat their last one)."""
        c_all, s_all = self._per_point(name)
        return c_all[:-1], s_all[:-1]

    def _per_point(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(n+1, L) intercepts and slopes: the lines of point k hold on [floor_k, ceil_k]."""
        c_all = np.empty((self.n + 1, MAX_LINES))
        s_all = np.empty((self.n + 1, MAX_LINES))
        # Spans end at the next of SPAN_LEVELS speeds above ceil_k and start at the one below
        # floor_k, so cells share hulls (a wider span is still valid).
        grid = np.linspace(0.0, float(np.sqrt(2.0 * np.max(self.ceil_e))) + 1e-9, SPAN_LEVELS)
        ceil = 0.5 * grid[np.minimum(np.searchsorted(grid, np.sqrt(2.0 * self.ceil_e)),
                                     SPAN_LEVELS - 1)] ** 2
        floor = 0.5 * grid[np.maximum(np.searchsorted(grid, np.sqrt(2.0 * self.floor_e),
                                                      side="right") - 1, 0)] ** 2
        for k in range(self.n + 1):
            c, s = self.env.lines(name, float(floor[k]), float(ceil[k]))
            pad = MAX_LINES - len(c)
            c_all[k] = np.concatenate([c, np.full(pad, c[-1])])
            s_all[k] = np.concatenate([s, np.full(pad, s[-1])])
        return c_all, s_all

    def _static_rows(self) -> "Rows":
        n, ds = self.n, self.ds
        k = np.arange(n)
        rows = Rows()
        # Traction: E_{k+1} - E_k <= ds (line(E_k) - static_k) per line, and <= ds a_max.
        cs, ss = self._per_cell("trac")
        for j, m in _distinct(ss):
            rows.add([(k[m] + 1, 1.0), (k[m], -1.0 - ds * ss[m, j])],
                     ds * (cs[m, j] - self.stat_lo[m]))
        if self.a_max is not None:
            rows.add([(k + 1, 1.0), (k, -1.0)], np.full(n, ds * self.a_max))
        # Braking: E_k - E_{k+1} <= ds D_k(E_k), D_k <= line + static_k (each line) and,
        # with a deceleration limit, D_k <= max(d_max, davis_max + static_k).
        cs, ss = self._per_cell("brake")
        for j, m in _distinct(ss):
            rows.add([(k[m], 1.0 - ds * ss[m, j]), (k[m] + 1, -1.0)],
                     ds * (cs[m, j] + self.stat_hi[m]))
        if self.d_max is not None:
            rows.add([(k, 1.0), (k + 1, -1.0)],
                     ds * np.maximum(self.d_max, self.env.davis_max + self.stat_hi))
        # Work: w_k >= E_{k+1} - E_k + ds ((R_lo(E_k) + R_lo(E_{k+1})) / 2 + static_k) (and
        # w_k >= 0: bounds), R_lo the j-th line of each end's hull (a subset of the pairs).
        for coefs, rhs in self._work_planes():
            rows.add(coefs + [(self.iw + coefs[1][0], -1.0)], rhs)
        if self.net:
            self._regen_rows(rows)
        # Power: w_k <= rho_k P_k tau_k (see _power_rows).
        self._power_rows(rows)
        # Time: sum_k tau_k <= T_D.
        rows.add([(self.it + k, 1.0)], np.array([self.trip_time_s]), one_row=True)
        return rows

    def _work_planes(self):
        """([(E_{k+1} columns, coefficients), (E_k columns, coefficients)], rhs) of the planes
        f_k ds >= ..., f_k ds = E_{k+1} - E_k + ds ((R_k(E_k) + R_k(E_{k+1})) / 2), with the
        j-th line of the lower resistance hull at both ends (`Track.resistance_over`)."""
        n, ds = self.n, self.ds
        k = np.arange(n)
        cp, sp = self._per_point("res")
        cs, ss, cn, sn = cp[:-1], sp[:-1], cp[1:], sp[1:]
        out = []
        for j in range(MAX_LINES):
            m = np.ones(n, dtype=bool) if j == 0 else ((ss[:, j] != ss[:, j - 1])
                                                        | (sn[:, j] != sn[:, j - 1]))
            if not m.any():
                continue
            out.append(([(k[m] + 1, 1.0 + 0.5 * ds * sn[m, j]),
                         (k[m], -1.0 + 0.5 * ds * ss[m, j])],
                        -ds * (0.5 * (cs[m, j] + cn[m, j]) + self.stat_lo[m])))
        return out

    def _regen_rows(self, rows: "Rows") -> None:
        """Objective "net": z_k, the cell's net electrical energy per unit mass, is at least
        each piece of a member's max(f_k / eta_t, r eta_b f_k, -r eta_b F_e(v_k)) ds
        (model/energy.py): f_k ds = E_{k+1} - E_k + ds (R_k(E_k) + R_k(E_{k+1})) / 2 >= the same
        with the j-th line of the lower resistance hull at both ends (`_work_planes`), and
        F_e <= every line of its upper concave hull over [floor_k, ceil_k]. `_cut_rows` adds
        the r1 (v_k + v_{k+1}) / 2 form of the first two."""
        n, ds, track = self.n, self.ds, self.track
        k = np.arange(n)
        for factor in self._factors:
            for coefs, rhs in self._work_planes():
                cells = coefs[1][0]
                rows.add([(col, factor * val) for col, val in coefs]
                         + [(self.ig + cells, -1.0)], factor * rhs)
        c = track.regen_credit
        cs, ss = self._per_cell("regen")
        for j, m in _distinct(ss):
            rows.add([(k[m], -c * ds * ss[m, j]), (self.ig + k[m], -1.0)], c * ds * cs[m, j])

    @property
    def _factors(self) -> tuple[float, float]:
        """The slopes of the net cost's two pieces in the net force: 1 / eta_t, r eta_b."""
        return 1.0 / self.track.traction_efficiency, self.track.regen_credit

    def _cost(self) -> np.ndarray:
        """Traction work sum_k w_k, or (objective "net") the net electrical energy
        sum_k (z_k + P_aux tau_k / m), per unit effective mass."""
        cost = np.zeros(self.nv)
        track = self.track
        if not self.net:
            cost[self.iw:self.it] = 1.0
            return cost
        cost[self.it:self.ig] = track.aux_power_w_per_kg
        cost[self.ig:] = 1.0
        return cost

    def _power_rows(self, rows: "Rows") -> None:
        """w_k <= rho_k P_k tau_k. A member's traction force F_k is at most the envelope at v_k
        plus half the resistance's rise over the cell (it is booked with the resistance
        averaged over the cell), at most delta_k = ds A_hi (max dR/dE) / 2; so
        F_k v_k <= P_k, the largest F_max(v) v over the cell's speed span plus delta_k times its
        top speed; its work F_k ds = F_k v_k ds / v_k <= P_k tau_k (v_k + v_{k+1}) / (2 v_k),
        and the speed ratio is at most rho_k = (1 + sqrt(1 + 2 ds A_hi / v_lo^2)) / 2 with v_lo
        the cell's floor speed and A_hi the largest acceleration over its span."""
        n, ds, track = self.n, self.ds, self.track
        speeds = np.arange(len(track.trac_tab)) * TABLE_STEP_MPS
        force = track.trac_tab + track.davis_tab            # share F_max(v) / m
        v_lo = np.sqrt(2.0 * self.floor_e[:-1])
        v_hi = np.sqrt(2.0 * self.ceil_e[:-1])
        i_lo = np.maximum(np.floor(v_lo / TABLE_STEP_MPS).astype(int) - 1, 0)
        i_hi = np.minimum(np.ceil(v_hi / TABLE_STEP_MPS).astype(int) + 1, len(speeds) - 1)
        power = force * speeds
        accel = track.trac_tab
        with np.errstate(divide="ignore", invalid="ignore"):
            rise = np.diff(track.davis_tab) / np.diff(0.5 * speeds ** 2)   # dR_b/dE
        rise = np.append(np.maximum(rise, 0.0), 0.0)
        quad_up = 2.0 * np.maximum(track.quad[:-1], 0.0)                   # d(q v^2)/dE
        k_ok, p_k, rho_k = [], [], []
        for k in range(n):
            if v_lo[k] <= 0.5:
                continue
            p_max = float(np.max(power[i_lo[k]:i_hi[k] + 1]))
            a_hi = float(np.max(accel[i_lo[k]:i_hi[k] + 1])) - float(self.stat_lo[k])
            if self.a_max is not None:
                a_hi = min(a_hi, self.a_max)
            a_hi = max(a_hi, 0.0)
            # speeds up to the next point's top: v_{k+1} lies there
            i_next = min(int(np.ceil(v_hi[min(k + 1, n - 1)] / TABLE_STEP_MPS)) + 1,
                         len(speeds) - 1)
            slope = float(np.max(rise[i_lo[k]:max(i_hi[k], i_next) + 1])) + quad_up[k]
            delta = 0.5 * ds * a_hi * slope
            k_ok.append(k)
            p_k.append(p_max + delta * float(v_hi[k]))
            rho_k.append(0.5 * (1.0 + math.sqrt(1.0 + 2.0 * ds * a_hi / v_lo[k] ** 2)))
        if k_ok:
            kk = np.array(k_ok)
            rows.add([(self.iw + kk, 1.0), (self.it + kk, -np.array(rho_k) * np.array(p_k))],
                     np.zeros(len(kk)))

    def _cut_rows(self, a: np.ndarray, b: np.ndarray) -> "Rows":
        """Tangent planes of t_k at (E_k, E_{k+1}) = (a, b), and the r1 v_k inequality."""
        n, ds = self.n, self.ds
        k = np.arange(n)
        rows = Rows()
        # E_0 and E_n are fixed: their cells get the tangent of t in the free end only.
        a, b = np.maximum(a, E_FLOOR), np.maximum(b, E_FLOOR)
        a[0], b[-1] = self.e_start, self.e_end
        va, vb = np.sqrt(2.0 * a), np.sqrt(2.0 * b)
        t0 = 2.0 * ds / (va + vb)
        g = -2.0 * ds / (va + vb) ** 2            # dt/dv_k = dt/dv_{k+1}; dv/dE = 1 / v
        ga, gb = g / np.maximum(va, 1e-12), g / np.maximum(vb, 1e-12)
        ga[0], gb[-1] = 0.0, 0.0
        # t0 + ga (E_k - a) + gb (E_{k+1} - b) <= tau_k
        rows.add([(k, ga), (k + 1, gb), (self.it + k, -1.0)], ga * a + gb * b - t0)
        if self.r1 > 0.0:
            # (v_k + v_{k+1}) / 2 = ds / t_k >= (q0 + q1 (tau_k - t0)) / 2 (tangent of the
            # convex 2 ds / tau below it); then w_k >= E_{k+1} - E_k + ds (static_k
            # + (rest(E_k) + rest(E_{k+1})) / 2 + r1 (v_k + v_{k+1}) / 2), with one line of the
            # convex rest = R - r1 v at each end (the one at a, at b; any line is below rest).
            q0, q1 = 2.0 * ds / t0, -2.0 * ds / t0 ** 2
            cp, sp = self._rest
            j = np.argmax(cp[:-1] + sp[:-1] * a[:, None], axis=1)
            jn = np.argmax(cp[1:] + sp[1:] * b[:, None], axis=1)
            ci, si = cp[k, j], sp[k, j]
            cn, sn = cp[k + 1, jn], sp[k + 1, jn]
            r1 = self.r1
            coefs = [(k + 1, 1.0 + 0.5 * ds * sn), (k, -1.0 + 0.5 * ds * si),
                     (self.it + k, 0.5 * ds * r1 * q1)]
            rhs = (-ds * (0.5 * (ci + cn) + self.stat_lo)
                   - 0.5 * ds * r1 * (q0 - q1 * t0))
            rows.add(coefs + [(self.iw + k, -1.0)], rhs)
            if self.net:   # the same lower bound of f_k ds in both pieces of z_k
                for factor in self._factors:
                    rows.add([(col, factor * val) for col, val in coefs]
                             + [(self.ig + k, -1.0)], factor * rhs)
        return rows

    def solve(self, seeds: list[np.ndarray], time_tol_s: float, max_rounds: int) -> LowerBound:
        n, p = self.n, self.problem
        self.floor_e, self.ceil_e = self.speed_bounds()
        self._rest = self._per_point("rest") if self.r1 > 0.0 else None
        static = self._static_rows()
        time_row = static.count - 1      # sum tau <= T_D is the last static row
        rows = Rows.join([static] + [self._cut_rows(e[:-1], e[1:]) for e in seeds])
        bounds = [(float(lo), float(hi)) for lo, hi in zip(self.floor_e, self.ceil_e)]
        bounds[0] = (self.e_start,) * 2
        bounds[n] = (self.e_end,) * 2
        bounds += [(0.0, None)] * (2 * n) + [(None, None)] * (self.nv - 3 * n - 1)
        cost = self._cost()
        # the net energy may be near zero or negative: gains count against at least 1 % of
        # the fastest profile's traction work
        floor_fun = 0.01 * self.track.energy_scale_j / self.track.m_eff_kg if self.net else 0.0
        rounds = 0
        while True:
            rounds += 1
            a_ub, b_ub = rows.matrix(self.nv)
            res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method=LP_METHOD)
            if res.status != 0:
                raise InfeasibleError(f"the relaxation at the trip time {self.trip_time_s:g} s "
                                      f"has no solution: {res.message}")
            e = res.x[:n + 1]
            times = res.x[self.it:self.it + n]
            slack = float(np.sum(self._time(e[:-1], e[1:])) - np.sum(times))
            # More cuts could raise the LP by about (time price) x slack: stop when that is
            # negligible (the bound is valid after every round either way).
            price = abs(float(res.ineqlin.marginals[time_row]))
            scale = max(abs(float(res.fun)), floor_fun) if self.net else float(res.fun)
            if (slack <= time_tol_s or price * slack <= GAIN_TOL * scale
                    or rounds >= max_rounds):
                break
            rows = Rows.join([rows, self._cut_rows(e[:-1], e[1:])])
        value = float(res.fun) * self.track.m_eff_kg
        if self.net:   # lowered by SAFETY of its size or of 1 % of E_ref, whichever is larger
            margin = SAFETY * max(abs(value), floor_fun * self.track.m_eff_kg)
            return LowerBound(value - margin, rounds, max(slack, 0.0), e)
        return LowerBound(value * (1.0 - SAFETY), rounds, max(slack, 0.0), e)

    def violation(self, e: np.ndarray) -> float:
        """Largest violation of the LP's rows and bounds by the profile E (n+1,) of the grid
        model, with tau_k = t_k and w_k = its traction work per unit mass: <= 0 (up to
        rounding) for every member, which is what makes the LP optimum a bound."""
        if not hasattr(self, "_rows_built"):
            self.floor_e, self.ceil_e = self.speed_bounds()
            self._rest = self._per_point("rest") if self.r1 > 0.0 else None
            self._rows_built = True
        n, ds, track = self.n, self.ds, self.track
        e = np.asarray(e, dtype=float)
        v = np.sqrt(2.0 * np.maximum(e, 0.0))
        force = track.cell_force(e)
        w = np.maximum(force, 0.0) * ds
        t = self._time(e[:-1], e[1:])
        x = np.concatenate([e, w, t])
        if self.net:
            z = track.cell_cost(v[:-1], force, np.zeros(n))
            x = np.concatenate([x, z])
        rows = Rows.join([self._static_rows(), self._cut_rows(e[:-1], e[1:])])
        a_ub, b_ub = rows.matrix(self.nv)
        scale = np.maximum(np.abs(a_ub).max(axis=1).toarray().ravel(), 1.0)
        rows_v = float(np.max((a_ub @ x - b_ub) / scale))
        bound_v = float(max(np.max(self.floor_e - e), np.max(e - self.ceil_e)))
        return max(rows_v, bound_v)

    def _time(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        v = np.sqrt(2.0 * np.maximum(a, 0.0)) + np.sqrt(2.0 * np.maximum(b, 0.0))
        return 2.0 * self.ds / np.maximum(v, 1e-12)


def lower_bound(problem: PlanningProblem, seeds: list[np.ndarray] | None = None,
                trip_time_s: float | None = None,
                time_tol_s: float = 1e-3, max_rounds: int = 60) -> LowerBound:
    """Certified lower bound on the traction work of every profile of the grid model that
    meets `trip_time_s` (default: problem.trip_time_s; see module doc). `seeds`: E profiles
    (n+1,) at which the first time tangents are placed (for example the exact method's path);
    the ceiling is always one."""
    relax = _Relaxation(problem, trip_time_s)
    track = problem.track
    start = [np.maximum(track.ceiling_e, E_FLOOR)]
    for e in seeds or []:
        start += [np.asarray(e, dtype=float) * f for f in (0.9, 1.0, 1.1)]
    return relax.solve(start, time_tol_s, max_rounds)
