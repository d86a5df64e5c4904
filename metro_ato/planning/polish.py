"""Local stage of the exact method: sequential linear programs on inner restrictions.

From a feasible path of the grid model (the DP's), each iteration solves a linear program over
the columns of the certified bound (E_k, w_k, tau_k; `lp_rows.GridLayout`) in a trust region
|v_k - v_k^c| <= r around the current path E^c. Each nonlinear function of the model is replaced
in the region by a piecewise-linear function through its value at E^c on the safe side of it:

* envelopes (E_{k+1} - E_k <= ds A_k(E_k), E_k - E_{k+1} <= ds D_k(E_k)): the two lines through
  (E^c, f(E^c)) with the smallest secant slope to its right and the largest to its left; each
  lies below f on its side, so their minimum lies below f in the whole region. The vehicle's
  acceleration and deceleration limits are rows of their own.
* resistance in the work, w_k >= E_{k+1} - E_k + ds (R_k(E_k) + R_k(E_{k+1})) / 2, w_k >= 0:
  for each end the lines with the largest secant slope to the right and the smallest to the
  left; their maximum lies above R (four planes, the combinations of the two ends).
* time, t_k = h(v_k + v_{k+1}) with h(u) = 2 ds / u: h is convex and decreasing, so its secants
  from u^c to the ends of u's range lie above it on their sides; v = sqrt(2E) is concave, so
  its secants to the region's ends lie below it. The eight planes (two secants of h times two
  of each speed) have a maximum above t_k, and sum_k tau_k <= T_D.

With the objective "net" (`Track.cell_cost`) a column z_k per cell is at least each piece of
max(f / eta_t, r eta_b f, -r eta_b F_e) ds, f from both upper lines of R and F_e from both
lower lines of the electric brake's envelope (`Restriction._regen_rows`), and the LP
minimises sum z_k + P_aux tau_k / m.

The tables are linear in v between entries, hence convex or concave in E on each piece, so a
secant slope from E^c is extreme at a table speed, at an end of the region or at E^c itself (a
one-sided derivative): those are the points sampled. Every LP solution is therefore a path of
the grid model that meets T_D, with a traction work at most the LP's objective, and the current
path is feasible for the LP: the energy falls monotonically from the DP's path. The restriction
costs O(r) against the true model, so the radius shrinks when an iteration gains little, and
the iteration stops after two such iterations in a row (or at `max_iterations`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from metro_ato.planning.dynamic_program import path_totals
from metro_ato.planning.lp_rows import GridLayout, Rows
from metro_ato.planning.problem import TABLE_STEP_MPS, PlanningProblem, Track

START_RADIUS_MPS = 1.0
MIN_RADIUS_MPS = 2e-3
SHRINK = 0.35
DERIVATIVE_STEP = 1e-7   # relative step of the one-sided derivative samples
LP_METHOD = "highs"   # dual simplex: faster than the interior point on these box-tight LPs


@dataclass(frozen=True)
class Polished:
    """A path after the sequential-LP polish that meets the running time."""
    e: np.ndarray            # (n+1,) v^2/2 of the final path
    energy_j: float
    time_s: float
    iterations: int          # linear programs solved
    radius_mps: float        # trust radius at the end


class _Functions:
    """The model's functions of E per cell, as the planner reads its tables."""

    def __init__(self, track: Track) -> None:
        self.track = track

    def traction(self, k, v):
        return self.track.traction_accel(k, v, capped=False)

    def braking(self, k, v):
        return self.track.braking_decel(k, v, capped=False)

    def resistance(self, k, v):
        return self.track.resistance(k, v)

    def regen(self, k, v):
        return self.track.regen_force(v)


def _samples(e_c: np.ndarray, v_lo: np.ndarray, v_hi: np.ndarray, radius: float) -> np.ndarray:
    """E sample points (n, P) per cell: table speeds inside the region, its ends and both sides
    of E^c (NaN where unused)."""
    width = int(np.ceil(2.0 * radius / TABLE_STEP_MPS)) + 2
    first = np.ceil(v_lo / TABLE_STEP_MPS)
    speeds = (first[:, None] + np.arange(width)[None, :]) * TABLE_STEP_MPS
    speeds = np.where(speeds < v_hi[:, None], speeds, np.nan)
    delta = DERIVATIVE_STEP * np.maximum(e_c, 1.0)
    near = np.stack([e_c - delta, e_c + delta], axis=1)
    near = np.where((near >= 0.5 * v_lo[:, None] ** 2) & (near <= 0.5 * v_hi[:, None] ** 2),
                    near, np.nan)
    ends = 0.5 * np.stack([v_lo, v_hi], axis=1) ** 2
    return np.concatenate([0.5 * speeds ** 2, ends, near], axis=1)


def _secant_slopes(f, k: np.ndarray, e_c: np.ndarray, samples: np.ndarray,
                   below: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f(E^c), left slope, right slope) of the two lines through (E^c, f(E^c)) that bound f
    from below (`below`) or above on the region."""
    f_c = f(k, np.sqrt(2.0 * e_c))
    f_s = f(k[:, None], np.sqrt(2.0 * np.nan_to_num(samples, nan=0.0)))
    gap = samples - e_c[:, None]
    tiny = 1e-12 * np.maximum(e_c, 1.0)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (f_s - f_c[:, None]) / gap
    right = np.isfinite(samples) & (gap > tiny)
    left = np.isfinite(samples) & (gap < -tiny)
    if below:
        s_r = np.where(right, slope, np.inf).min(axis=1)
        s_l = np.where(left, slope, -np.inf).max(axis=1)
    else:
        s_r = np.where(right, slope, -np.inf).max(axis=1)
        s_l = np.where(left, slope, np.inf).min(axis=1)
    s_r = np.where(np.isfinite(s_r), s_r, np.where(np.isfinite(s_l), s_l, 0.0))
    s_l = np.where(np.isfinite(s_l), s_l, s_r)
    return f_c, s_l, s_r


class Restriction:
    """The LP of one iteration around E^c with trust radius r (per unit effective mass)."""

    def __init__(self, problem: PlanningProblem, trip_time_s: float) -> None:
        self.problem, self.track = problem, problem.track
        self.n, self.ds = self.track.n_cells, self.track.ds_m
        self.layout = GridLayout(self.n)
        self.trip_time_s = trip_time_s
        self.fns = _Functions(self.track)
        self.top_v = np.sqrt(2.0 * np.maximum(self.track.brake_curve_e, 0.0))

    def region(self, e_c: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        v_c = np.sqrt(2.0 * np.maximum(e_c, 0.0))
        v_lo = np.maximum(v_c - radius, 0.5 * v_c)
        v_hi = np.maximum(np.minimum(v_c + radius, self.top_v), v_c)
        v_lo[[0, -1]] = v_c[[0, -1]]
        v_hi[[0, -1]] = v_c[[0, -1]]
        return v_lo, v_hi

    def rows(self, e_c: np.ndarray, radius: float) -> tuple[Rows, list]:
        n, ds, lay, track = self.n, self.ds, self.layout, self.track
        k = np.arange(n)
        v_lo, v_hi = self.region(e_c, radius)
        cell_e = e_c[:-1]
        samples = _samples(cell_e, v_lo[:-1], v_hi[:-1], radius)
        step = np.diff(e_c)                  # E_{k+1} - E_k of the current path
        rows = Rows()
        # Traction: E_{k+1} - E_k <= ds (f_c + s (E_k - E^c_k)), both lines.
        f_c, s_l, s_r = _secant_slopes(self.fns.traction, k, cell_e, samples, below=True)
        fix = np.maximum(step - ds * f_c, 0.0)
        for s in (s_l, s_r):
            rows.add([(k + 1, 1.0), (k, -1.0 - ds * s)], ds * (f_c - s * cell_e) + fix)
        if track.a_max is not None:
            rows.add([(k + 1, 1.0), (k, -1.0)],
                     np.maximum(np.full(n, ds * track.a_max), step))
        # Braking: E_k - E_{k+1} <= ds D_k(E_k), D = max(min(d, d_max), R): the branch that is
        # larger at E^c (either is below D).
        v_cell = np.sqrt(2.0 * cell_e)
        d_raw = self.fns.braking(k, v_cell)
        d_cap = d_raw if track.d_max is None else np.minimum(d_raw, track.d_max)
        coast = self.fns.resistance(k, v_cell) > d_cap
        g_c, b_l, b_r = _secant_slopes(self.fns.braking, k, cell_e, samples, below=True)
        r_c, c_l, c_r = _secant_slopes(self.fns.resistance, k, cell_e, samples, below=True)
        g_c, b_l, b_r = (np.where(coast, r, b) for r, b in ((r_c, g_c), (c_l, b_l), (c_r, b_r)))
        fix = np.maximum(-step - ds * g_c, 0.0)
        for s in (b_l, b_r):
            rows.add([(k, 1.0 - ds * s), (k + 1, -1.0)], ds * (g_c - s * cell_e) + fix)
        if track.d_max is not None:
            rows.add([(k, 1.0), (k + 1, -1.0)],
                     np.where(coast, np.inf, np.maximum(ds * track.d_max, -step)))
        # Work: w_k >= E_{k+1} - E_k + ds (R_k(E_k) + R_k(E_{k+1})) / 2 with each R above
        # both of its upper lines (the four combinations).
        work = self._work_pieces(k, e_c, v_lo, v_hi, radius, samples)
        for c_k, c_k1, const in work:
            rows.add([(k + 1, c_k1), (k, c_k), (lay.iw + k, -1.0)], -const)
        if track.net:
            self._regen_rows(rows, k, cell_e, samples, work)
        self._time_rows(rows, e_c, v_lo, v_hi)
        bounds = [(0.5 * lo * lo, 0.5 * hi * hi) for lo, hi in zip(v_lo, v_hi)]
        bounds[0] = (float(e_c[0]),) * 2
        bounds[n] = (float(e_c[n]),) * 2
        bounds += [(0.0, None)] * (2 * n) + [(None, None)] * (self.size - 3 * n - 1)
        return rows, bounds

    def _work_pieces(self, k, e_c, v_lo, v_hi, radius, samples) -> list:
        """(coefficient of E_k, of E_{k+1}, constant) of the four planes above
        f_k ds = E_{k+1} - E_k + ds (R_k(E_k) + R_k(E_{k+1})) / 2 in the region: each R by
        the upper lines through its value at E^c (`Track.resistance_over`)."""
        half = 0.5 * self.ds
        cell_e, next_e = e_c[:-1], e_c[1:]
        r_c, u_l, u_r = _secant_slopes(self.fns.resistance, k, cell_e, samples, below=False)
        ahead = _samples(next_e, v_lo[1:], v_hi[1:], radius)
        r_n, n_l, n_r = _secant_slopes(self.fns.resistance, k, next_e, ahead, below=False)
        return [(-1.0 + half * s, 1.0 + half * t,
                 half * (r_c - s * cell_e) + half * (r_n - t * next_e))
                for s in (u_l, u_r) for t in (n_l, n_r)]

    @property
    def size(self) -> int:
        """Columns: the layout's, then (objective "net") the cell costs z_k."""
        return self.layout.size + (self.n if self.track.net else 0)

    def _regen_rows(self, rows: Rows, k: np.ndarray, cell_e: np.ndarray, samples: np.ndarray,
                    work) -> None:
        """Objective "net": z_k, the cell's net electrical energy per unit mass, is at least
        each piece of max(f / eta_t, r eta_b f, -r eta_b F_e(E_k)) ds (model/energy.py, with
        f ds taken at the planes `work` of `_work_pieces` and F_e at both lower lines of
        it), which is >= the path's own cost: every LP solution costs at most z."""
        ds, iz = self.ds, self.layout.size
        track = self.track
        for factor in (1.0 / track.traction_efficiency, track.regen_credit):
            for c_k, c_k1, const in work:
                rows.add([(k + 1, factor * c_k1), (k, factor * c_k), (iz + k, -1.0)],
                         -factor * const)
        f_c, s_l, s_r = _secant_slopes(self.fns.regen, k, cell_e, samples, below=True)
        c = track.regen_credit
        for s in (s_l, s_r):
            rows.add([(k, -c * ds * s), (iz + k, -1.0)], c * ds * (f_c - s * cell_e))

    def _time_rows(self, rows: Rows, e_c: np.ndarray, v_lo: np.ndarray,
                   v_hi: np.ndarray) -> None:
        n, ds, lay = self.n, self.ds, self.layout
        k = np.arange(n)
        v_c = np.sqrt(2.0 * np.maximum(e_c, 0.0))
        e_lo, e_hi = 0.5 * v_lo ** 2, 0.5 * v_hi ** 2
        # Secants of the concave v(E) to the region's ends (0 at the fixed ends).
        with np.errstate(invalid="ignore", divide="ignore"):
            q_lo = np.where(e_c - e_lo > 1e-12, (v_c - v_lo) / (e_c - e_lo), 0.0)
            q_hi = np.where(e_hi - e_c > 1e-12, (v_hi - v_c) / (e_hi - e_c), 0.0)
        q_lo = np.where(e_c - e_lo > 1e-12, q_lo, q_hi)
        q_hi = np.where(e_hi - e_c > 1e-12, q_hi, q_lo)
        q_lo[[0, -1]] = 0.0
        q_hi[[0, -1]] = 0.0
        u_c = v_c[:-1] + v_c[1:]
        u_lo, u_hi = v_lo[:-1] + v_lo[1:], v_hi[:-1] + v_hi[1:]
        h_c = 2.0 * ds / np.maximum(u_c, 1e-9)
        tangent = -2.0 * ds / np.maximum(u_c, 1e-9) ** 2
        with np.errstate(invalid="ignore", divide="ignore"):
            s_lo = np.where(u_c - u_lo > 1e-12,
                            (2.0 * ds / np.maximum(u_lo, 1e-9) - h_c) / (u_lo - u_c), tangent)
            s_hi = np.where(u_hi - u_c > 1e-12, (2.0 * ds / u_hi - h_c) / (u_hi - u_c), tangent)
        for s in (s_lo, s_hi):
            for qa in (q_lo[:-1], q_hi[:-1]):
                for qb in (q_lo[1:], q_hi[1:]):
                    # tau_k >= h_c + s (qa (E_k - E^c_k) + qb (E_{k+1} - E^c_{k+1}))
                    rows.add([(k, s * qa), (k + 1, s * qb), (lay.it + k, -1.0)],
                             s * qa * e_c[:-1] + s * qb * e_c[1:] - h_c)
        rows.add([(lay.it + k, 1.0)], np.array([self.trip_time_s]), one_row=True)

    def objective(self, size: int) -> np.ndarray:
        """The LP's cost over `size` columns (>= self.size): the problem's objective, the
        traction work or (objective "net") sum z + P_aux tau / m (model/energy.py)."""
        cost = np.zeros(size)
        lay, track = self.layout, self.track
        if track.net:
            cost[lay.it:lay.size] = track.aux_power_w_per_kg
            cost[lay.size:self.size] = 1.0
        else:
            cost[lay.iw:lay.it] = 1.0
        return cost

    def solve(self, e_c: np.ndarray, radius: float) -> np.ndarray | None:
        rows, bounds = self.rows(e_c, radius)
        a_ub, b_ub = rows.matrix(self.size)
        keep = np.isfinite(b_ub)
        cost = self.objective(self.size)
        res = linprog(cost, A_ub=a_ub[keep], b_ub=b_ub[keep], bounds=bounds, method=LP_METHOD)
        if res.status != 0:
            return None
        e = np.array(res.x[:self.n + 1])
        e[0], e[-1] = e_c[0], e_c[-1]
        return np.maximum(e, 0.0)


def gain_scale(track, energy_j: float) -> float:
    """What an iteration's gain in the objective is relative to: the net energy may be near
    zero or negative, so its gains count against at least 1 % of the fastest profile's
    traction work."""
    return (max(abs(energy_j), 0.01 * track.energy_scale_j) if track.net
            else max(energy_j, 1.0))


def polish(problem: PlanningProblem, e_start: np.ndarray, trip_time_s: float | None = None,
           max_iterations: int = 40, tolerance: float = 2e-5,
           radius_mps: float = START_RADIUS_MPS) -> Polished:
    """Lower the traction work of the feasible path `e_start` (E at the grid points) while it
    meets `trip_time_s` (default: the problem's T_D), by the iteration of the module doc."""
    target = problem.trip_time_s if trip_time_s is None else float(trip_time_s)
    track = problem.track
    lp = Restriction(problem, target)
    e = np.array(e_start, dtype=float)
    energy, time = (float(x) for x in path_totals(track, e))
    radius, count, stalled = float(radius_mps), 0, 0
    while count < max_iterations and radius >= MIN_RADIUS_MPS and stalled < 2:
        count += 1
        trial = lp.solve(e, radius)
        if trial is None:
            radius *= SHRINK
            stalled += 1
            continue
        t_energy, t_time = (float(x) for x in path_totals(track, trial))
        if t_energy > energy or t_time > target + 1e-6:
            radius *= SHRINK   # rounding of the LP: keep the current path
            stalled += 1
            continue
        gain = (energy - t_energy) / gain_scale(track, energy)
        e, energy, time = trial, t_energy, t_time
        if gain < tolerance:
            radius *= SHRINK   # two small gains in a row end the polish
            stalled += 1
        else:
            stalled = 0
    return Polished(e, energy, time, count, radius)
