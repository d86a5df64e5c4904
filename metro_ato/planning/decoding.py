"""Coast-mode profile model: decision vector -> driving modes -> profile (paper Sec. 4.2).

Decision vector u in [0, 1]^D (every method searches the unit cube):
  * u[0:S]      cruise speed of each speed-limit section i: v_i = (0.3 + 0.7 u) top_i
  * u[S:2S]     coast start in section i at fraction u of the section (u >= 0.999: no coast)
  * u[2S:2S+H]  coast strategy at each of the H high-to-low limit changes (Fig. 10):
                u < 0.5 -> x1: the coast ends at the lower-limit section and the train then
                drives to that section's cruise speed (braking if still faster);
                u >= 0.5 -> x2: the coast goes on across the change until the braking curve.
  * u[-1]       the jerk limit of the mode transitions, j = 0.3 + 1.2 u m/s^3.

Driving law per grid cell, for every candidate at once (numpy over the population):
  drive towards v_i: a = min(a_trac, sqrt(2 j (v_i - v))) when slower, -min(d_s, sqrt(2 j
  (v - v_i))) when faster (the jerk-limited approach of a speed); coast: a = -R / m_eff;
  never above a_curve + sqrt(2 j (v_curve - v)) so the train meets the service braking curve
  (`braking_margin` of F_b,max, down to every limit drop and the stop) with jerk j; then the
  jerk limit |a_k - a_{k-1}| <= j dt and the envelopes; finally E_{k+1} is clamped under the
  service curve, so the profile never crosses the cap and stops at the end. In drive mode the
  cruise speed is also capped by the curve a braking-onset time (d / j) ahead, so a train
  riding a limit starts braking before the curve bends down instead of at the bend.
The jerk limit is part of the decoding: instant mode switches would give unbounded jerk. The
jerk of the result is measured afterwards and penalised (Eq. 17) where it exceeds the limit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from metro_ato.planning.problem import TABLE_STEP_MPS, PlanningProblem, Track
from metro_ato.sim.modes import Mode

CRUISE_LOW_FRACTION = 0.3
NO_COAST = 0.999
JERK_RANGE_MPS3 = (0.3, 1.5)
MIN_TIME_ACCEL = 0.05        # [m/s^2] floor of the cell-time estimate's acceleration
MIN_E = 0.5 * 0.05 ** 2      # below 5 cm/s inside the interval the candidate has stalled


@dataclass(frozen=True)
class Encoding:
    """Layout of the decision vector for one track."""

    n_sections: int
    drops: tuple[int, ...]   # sections followed by a lower limit (the H strategy genes)

    @classmethod
    def for_track(cls, track: Track) -> "Encoding":
        tops = [top for _, _, top in track.sections]
        drops = tuple(i for i in range(len(tops) - 1) if tops[i + 1] < tops[i] - 1e-6)
        return cls(len(tops), drops)

    @property
    def dim(self) -> int:
        return 2 * self.n_sections + len(self.drops) + 1


@dataclass(frozen=True)
class Batch:
    """Decoded profiles of P candidates on the n-cell grid."""

    e: np.ndarray          # (P, n+1) v^2/2 at the grid points
    a_mps2: np.ndarray     # (P, n) acceleration of each cell
    traction_n: np.ndarray  # (P, n)
    energy_j: np.ndarray   # (P,) traction work
    objective_j: np.ndarray   # (P,) the problem's objective (the traction work, or "net")
    time_s: np.ndarray     # (P,)
    peak_jerk_mps3: np.ndarray  # (P,)
    stalled: np.ndarray    # (P,) bool

    @property
    def v_mps(self) -> np.ndarray:
        return np.sqrt(2.0 * np.maximum(self.e, 0.0))


def _parameters(track: Track, enc: Encoding, u: np.ndarray):
    p = u.shape[0]
    s_count = enc.n_sections
    tops = np.array([top for _, _, top in track.sections])
    starts = np.array([a for a, _, _ in track.sections], dtype=float)
    ends = np.array([b for _, b, _ in track.sections], dtype=float)
    target = (CRUISE_LOW_FRACTION + (1.0 - CRUISE_LOW_FRACTION) * u[:, :s_count]) * tops
    frac = u[:, s_count:2 * s_count]
    coast_cell = np.where(frac >= NO_COAST, np.inf, starts + frac * (ends - starts))
    x2 = np.zeros((p, s_count), dtype=bool)
    for g, sec in enumerate(enc.drops):
        x2[:, sec] = u[:, 2 * s_count + g] >= 0.5
    lo, hi = JERK_RANGE_MPS3
    jerk = lo + (hi - lo) * u[:, -1]
    return target, coast_cell, x2, jerk


def decode(problem: PlanningProblem, u: np.ndarray, modes: bool = False):
    """Decode a population u (P, D) into profiles; with `modes`, also the driving mode of
    every cell (P, n) as `metro_ato.sim.Mode` values."""
    track = problem.track
    enc = Encoding.for_track(track)
    u = np.atleast_2d(np.clip(np.asarray(u, dtype=float), 0.0, 1.0))
    target, coast_cell, x2, jerk = _parameters(track, enc, u)
    p, n, ds = u.shape[0], track.n_cells, track.ds_m
    share = problem.braking_margin
    curve = track.service_curve_e
    curve_v = np.sqrt(2.0 * curve)
    e = np.full(p, 0.5 * problem.start_speed_mps ** 2)
    a_prev = np.zeros(p)
    persist = np.zeros(p, dtype=bool)
    # Rows per cell (contiguous writes); transposed at the end.
    e_rows = np.empty((n + 1, p))
    a_rows = np.empty((n, p))
    mode_rows = np.empty((n, p), dtype=np.int8) if modes else None
    e_rows[0] = e
    sec_of = np.empty(n, dtype=np.int64)
    last_of = np.zeros(n, dtype=bool)
    for i, (a, b, _) in enumerate(track.sections):
        sec_of[a:b] = i
        last_of[b - 1] = True
    target_rows = np.ascontiguousarray(target.T)
    coast_rows = np.ascontiguousarray(coast_cell.T)
    x2_rows = np.ascontiguousarray(x2.T)
    two_j = 2.0 * jerk
    look_s = float(np.median(track.braking_decel(np.arange(n), track.cap_mps[:-1]))) / jerk
    look_cells = look_s / ds
    pad = int(np.ceil(float(np.max(look_cells)) * float(np.max(curve_v)))) + 2
    curve_v_ahead = np.concatenate([curve_v, np.full(pad, curve_v[-1])])
    tables = np.stack([track.trac_tab, track.brake_tab, track.davis_tab])
    static = track.static.tolist()
    quad = track.quad.tolist()
    has_quad = bool(np.any(track.quad != 0.0))
    curve_l = curve.tolist()
    curve_vl = curve_v.tolist()
    inv_step = 1.0 / TABLE_STEP_MPS
    a_max = np.inf if track.a_max is None else track.a_max
    d_max = np.inf if track.d_max is None else track.d_max
    for k in range(n):
        sec = sec_of[k]
        v = np.sqrt(2.0 * e)
        # Nearest table entry (0.01 m/s apart): interpolating would double the cost.
        # (v <= the cap <= the top speed, inside the table by construction.)
        row = tables.take((v * inv_step + 0.5).astype(np.int64), axis=1)
        line_r = static[k] + quad[k] * v * v if has_quad else static[k]
        resist = row[2] + line_r
        a_tr = np.minimum(row[0] - line_r, a_max)
        d_br = np.maximum(np.minimum(row[1] + line_r, d_max), resist)
        d_srv = resist + share * (d_br - resist)
        # The cell's time at full traction: a lower estimate of its time, so the jerk limit
        # |a_k - a_{k-1}| <= j dt is kept, and at low speed the estimate stays finite (from
        # standstill the first cell takes sqrt(2 ds / a), not ds / v).
        dt = 2.0 * ds / (v + np.sqrt(v * v + 2.0 * ds * np.maximum(a_tr, MIN_TIME_ACCEL)))
        jdt = jerk * dt
        jdt2 = jdt * jdt
        # Look ahead along the curve by the time a jerk-limited brake onset takes, so a train
        # riding a limit starts braking before the curve bends down, not at the bend.
        ahead = curve_v_ahead[k + (v * look_cells).astype(np.int64)]
        err = np.minimum(target_rows[sec], ahead) - v
        # Largest x with x dt + x^2 / (2 j) <= |err|: meets the speed with a = 0 at jerk j.
        reach = np.sqrt(jdt2 + two_j * np.abs(err)) - jdt
        drive = np.minimum(np.maximum(np.copysign(reach, err), -d_srv), a_tr)
        own = coast_rows[sec] <= k
        want = np.where(own | persist, -resist, drive)
        slope = (curve_l[k + 1] - curve_l[k]) / ds
        gap = np.maximum(curve_vl[k] - v, 0.0)
        want = np.minimum(want, np.sqrt(jdt2 + two_j * gap) + (slope - jdt))
        acc = np.minimum(np.maximum(want, a_prev - jdt), a_prev + jdt)
        acc = np.minimum(np.maximum(acc, -d_br), a_tr)
        e_next = np.minimum(e + ds * acc, curve_l[k + 1])
        if k < n - 1:
            e_next = np.maximum(e_next, MIN_E)
        acc = (e_next - e) * (1.0 / ds)
        if modes:
            force = acc + resist
            mode_rows[k] = np.where(
                force > 1e-6, np.where(acc > 1e-4, Mode.TRACTION, Mode.CRUISE),
                np.where(force < -1e-6, Mode.BRAKE, Mode.COAST))
        if last_of[k]:
            persist = persist | (own & x2_rows[sec])
        persist = persist & (e_next < curve_l[k + 1] - 1e-9)  # the curve ends a coast
        a_rows[k] = acc
        a_prev = acc
        e = e_next
        e_rows[k + 1] = e
    e_all, a_all = e_rows.T, a_rows.T
    mode_all = mode_rows.T if modes else None
    batch = _summarise(track, e_all, a_all)
    return (batch, mode_all) if modes else batch


def _summarise(track: Track, e_all: np.ndarray, a_all: np.ndarray) -> Batch:
    ds = track.ds_m
    v = np.sqrt(2.0 * np.maximum(e_all, 0.0))
    force = track.cell_force(e_all)
    traction = np.maximum(track.m_eff_kg * force, 0.0)
    energy = traction.sum(axis=1) * ds
    dt = 2.0 * ds / np.maximum(v[:, :-1] + v[:, 1:], 1e-9)
    objective = (track.cell_cost(v[:, :-1], force, dt).sum(axis=1) * track.m_eff_kg
                 if track.net else energy)
    width = 0.5 * (dt[:, :-1] + dt[:, 1:])
    jerk = np.abs(np.diff(a_all, axis=1)) / width
    stalled = np.any(e_all[:, 1:-1] <= MIN_E * 1.0001, axis=1)
    return Batch(e=e_all, a_mps2=a_all, traction_n=traction, energy_j=energy,
                 objective_j=objective,
                 time_s=dt.sum(axis=1), peak_jerk_mps3=jerk.max(axis=1), stalled=stalled)


def profile_arrays(track: Track, e: np.ndarray, a: np.ndarray, mode: np.ndarray) -> dict:
    """One decoded profile as equal-length arrays over the grid points (the last sample is
    the stop, with a = 0 and the mode of the last cell)."""
    v = np.sqrt(2.0 * np.maximum(e, 0.0))
    dt = 2.0 * track.ds_m / np.maximum(v[:-1] + v[1:], 1e-9)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return {"s_m": track.s_m.copy(), "t_s": t, "v_mps": v,
            "a_mps2": np.append(a, 0.0), "mode": np.append(mode, mode[-1]).astype(np.int8)}
