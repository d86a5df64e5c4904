"""Global stage of the exact method: dynamic programming over (s, E) with multipliers on time.

V_k(E) = min over E' of [ W(E, E') + lambda dt(E, E') + V_{k+1}(E') ] on the grid model of
`problem.py`: in cell k the train goes from E = v^2/2 to any E' its envelopes allow,
E - ds D_k(E) <= E' <= E + ds A_k(E), under the full-braking curve (`Track.brake_curve_e`),
W = m ds max(0, (E' - E)/ds + (R_k(E) + R_k(E')) / 2) is the traction work (the resistance
averaged over the cell, `Track.resistance_over`) and dt = 2 ds / (v + v') the
cell's time. Each grid point has M levels of E, uniform from 0 to the braking curve. The
candidates E' of a level are every level of the next point inside its reachable interval
(partial traction and partial braking at the level spacing) and, off the levels with V
interpolated linearly, the four extreme actions: full traction, speed holding, coasting and
full braking (clamped under the braking curve, which rides a limit), and with the objective
"net" a fifth, the electric brake alone at its envelope (the most a cell regenerates). W is
then the cell's net electrical energy, `Track.cell_cost`. Without the partial
actions the running time jumps by whole cells of traction as lambda moves (on a short
section with a descent, 3 MJ at a time); with them it moves by a level.

Several multipliers are solved in one backward pass (numpy over lambda, the per-cell Python
loop is paid once), then each policy is driven forward from the true start state without
snapping, so every returned path is a feasible trajectory of the grid model. `sweep` returns
one path per multiplier; `optimal.py` brackets the trip time with it and polishes the path.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from metro_ato.planning.problem import PlanningProblem, Track

BIG = 1e30
MAX_WINDOW = 48      # next-point levels per state (a wider reach is strided)
ZERO_E = 1e-12       # stopping inside the interval is not allowed


@dataclass(frozen=True)
class DpPath:
    """One multiplier's policy driven from the start: E at the grid points and its totals."""

    e: np.ndarray              # (n+1,) v^2/2
    energy_j: float
    time_s: float
    multiplier_j_per_s: float


class LevelGrid:
    """The E levels of every grid point and the envelopes at them (per unit mass)."""

    def __init__(self, problem: PlanningProblem, m_levels: int) -> None:
        track = problem.track
        self.track, self.m = track, int(m_levels)
        self.e_start = 0.5 * problem.start_speed_mps ** 2
        self.e_end = 0.5 * problem.end_speed_mps ** 2
        self.top = np.maximum(track.brake_curve_e, 1e-9)
        self.step = self.top / (self.m - 1)
        self.levels = self.step[:, None] * np.arange(self.m)[None, :]
        cells = np.arange(track.n_cells)[:, None]
        v = np.sqrt(2.0 * self.levels[:-1])
        self.v = v
        self.resist, self.a_trac, self.d_brake = track.envelopes(cells, v)
        self._stages: dict[int, "_Stage"] = {}

    def stage(self, k: int) -> "_Stage":
        """Cell k's multiplier-free transition data (computed once per grid)."""
        if k not in self._stages:
            self._stages[k] = _Stage(self, k)
        return self._stages[k]


def _candidates(track: Track, k: int, e, v, resist, a_trac, d_brake, top_next, step_next, m):
    """Next-state candidates (..., C) of states e (...): the four extreme actions first,
    then the reachable levels of point k+1, and which of them are valid (invalid ones hold
    1.0, a placeholder the callers mask)."""
    ds = track.ds_m
    lo = np.maximum(e - ds * d_brake, 0.0)
    hi = np.minimum(e + ds * a_trac, top_next)
    hold = np.where(a_trac >= 0.0, e, e + ds * a_trac)
    actions = [e + ds * a_trac, hold, e - ds * resist, e - ds * d_brake]
    if track.net:   # the electric brake alone, at its envelope: the most it regenerates
        actions.append(e - ds * (resist + track.regen_force(v)))
    ext = np.stack(actions, axis=-1)
    ext = np.minimum(np.maximum(ext, lo[..., None]), hi[..., None])
    j_lo = np.maximum(np.ceil(lo / step_next - 1e-9), 1.0)
    j_hi = np.minimum(np.floor(hi / step_next + 1e-9), m - 1.0)
    width = int(np.max(j_hi - j_lo, initial=-1.0)) + 1
    if width > 0:
        stride = max(1, math.ceil(width / MAX_WINDOW))
        offs = np.arange(0, width, stride, dtype=float)
        j = j_lo[..., None] + offs
        cand = np.concatenate([ext, j * step_next], axis=-1)
        ok = np.concatenate([ext > ZERO_E, j <= j_hi[..., None]], axis=-1)
    else:
        cand = ext
        ok = ext > ZERO_E
    ok &= (lo <= hi)[..., None]
    return np.where(ok, cand, 1.0), ok


def _weights(e: np.ndarray, step: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower level index and weight of the upper one for linear interpolation at e on the
    uniform levels 0, step, ..., (m-1) step."""
    x = np.clip(e / step, 0.0, m - 1.0)
    j0 = np.minimum(x.astype(np.int64), m - 2)
    return j0, x - j0


def _interp_rows(values: np.ndarray, e: np.ndarray, step: float) -> np.ndarray:
    """values (L, M) at states e (L, C) of their own row: (L, C)."""
    j0, w = _weights(e, step, values.shape[1])
    rows = np.arange(len(values))[:, None]
    return values[rows, j0] * (1.0 - w) + values[rows, j0 + 1] * w


def _stage_costs(track: Track, k: int, e, v, resist, cand):
    """Traction work per unit mass [J/kg] and time [s] of moving from e to every candidate
    in cell k, the resistance averaged over the cell (`Track.resistance_over`)."""
    ds = track.ds_m
    v_next = np.sqrt(2.0 * cand)
    dt = 2.0 * ds / np.maximum(v[..., None] + v_next, 1e-9)
    force = (cand - e[..., None]) / ds + 0.5 * (resist[..., None]
                                                + track.resistance(k, v_next))
    if track.net:
        return track.cell_cost(v[..., None], force, dt), dt
    return np.maximum(force, 0.0) * ds, dt


def _last_cell(track: Track, grid: LevelGrid, lam: np.ndarray) -> np.ndarray:
    """V_{n-1}: exactly to the end speed in the last cell, when the envelopes allow it."""
    k, ds = track.n_cells - 1, track.ds_m
    e, v = grid.levels[k], grid.v[k]
    acc = (grid.e_end - e) / ds
    ok = (acc <= grid.a_trac[k] + 1e-12) & (acc >= -grid.d_brake[k] - 1e-12)
    v_end = math.sqrt(2.0 * grid.e_end)
    dt = 2.0 * ds / np.maximum(v + v_end, 1e-9)
    force = acc + track.resistance_over(k, v, np.full_like(v, v_end))
    work = track.cell_cost(v, force, dt) * track.m_eff_kg
    return np.where(ok[None, :], work[None, :] + lam[:, None] * dt[None, :], BIG)


class _Stage:
    """What cell k's transitions cost from every level of point k, whatever the multiplier:
    interpolation indices and weights into the next point's levels, work and time."""

    def __init__(self, grid: LevelGrid, k: int) -> None:
        track = grid.track
        e = grid.levels[k]
        cand, ok = _candidates(track, k, e, grid.v[k], grid.resist[k], grid.a_trac[k],
                               grid.d_brake[k], grid.top[k + 1], grid.step[k + 1], grid.m)
        work, self.dt = _stage_costs(track, k, e, grid.v[k], grid.resist[k], cand)
        self.j0, self.w = _weights(cand, grid.step[k + 1], grid.m)
        self.cost = np.where(ok, track.m_eff_kg * work, BIG)


def backward(grid: LevelGrid, lam: np.ndarray) -> list[np.ndarray]:
    """V_k (L, M) at the levels of every grid point k < n, for every multiplier in lam (L,)."""
    track = grid.track
    n = track.n_cells
    values: list[np.ndarray] = [None] * n  # type: ignore[list-item]
    values[n - 1] = _last_cell(track, grid, lam)
    lam3 = lam[:, None, None]
    for k in range(n - 2, -1, -1):
        st = grid.stage(k)
        v_next = values[k + 1]
        future = v_next[:, st.j0] * (1.0 - st.w) + v_next[:, st.j0 + 1] * st.w
        q = st.cost[None] + lam3 * st.dt[None] + future
        values[k] = np.minimum(q.min(axis=2), BIG)
    return values


def forward(grid: LevelGrid, values: list[np.ndarray], lam: np.ndarray) -> np.ndarray:
    """E paths (L, n+1) of every multiplier's policy from the true start state."""
    track = grid.track
    n, m_eff = track.n_cells, track.m_eff_kg
    count = len(lam)
    path = np.empty((count, n + 1))
    e = np.full(count, grid.e_start)
    path[:, 0] = e
    for k in range(n - 1):
        v = np.sqrt(2.0 * np.maximum(e, 0.0))
        resist, a_trac, d_brake = track.envelopes(k, v)
        cand, ok = _candidates(track, k, e, v, resist, a_trac, d_brake, grid.top[k + 1],
                               grid.step[k + 1], grid.m)
        work, dt = _stage_costs(track, k, e, v, resist, cand)
        future = _interp_rows(values[k + 1], cand, grid.step[k + 1])
        q = np.where(ok, m_eff * work + lam[:, None] * dt + future, np.inf)
        best = np.argmin(q, axis=1)
        rows = np.arange(count)
        # a dead end keeps E (reported as infeasible)
        e = np.where(ok[rows, best], cand[rows, best], e)
        path[:, k + 1] = e
    path[:, n] = grid.e_end
    return path


def path_totals(track: Track, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(objective [J]: the traction work, or the net electrical energy with the objective
    "net"; running time [s]) of E paths (..., n+1) on the grid."""
    ds = track.ds_m
    v = np.sqrt(2.0 * np.maximum(e, 0.0))
    force = track.cell_force(e)
    dt = 2.0 * ds / np.maximum(v[..., :-1] + v[..., 1:], 1e-9)
    if track.net:
        work = np.sum(track.cell_cost(v[..., :-1], force, dt), axis=-1) * track.m_eff_kg
    else:
        work = np.sum(np.maximum(force, 0.0), axis=-1) * ds * track.m_eff_kg
    time = np.sum(dt, axis=-1)
    return work, time


def sweep(grid: LevelGrid, multipliers_j_per_s: np.ndarray) -> list[DpPath]:
    """One path per multiplier (one backward pass for all of them)."""
    lam = np.asarray(multipliers_j_per_s, dtype=float)
    values = backward(grid, lam)
    paths = forward(grid, values, lam)
    work, time = path_totals(grid.track, paths)
    ok = _feasible(grid.track, paths)
    return [DpPath(paths[i], float(work[i]), float(time[i]) if ok[i] else math.inf,
                   float(lam[i])) for i in range(len(lam))]


def _feasible(track: Track, paths: np.ndarray) -> np.ndarray:
    """Rows that move within the envelopes in every cell and never stop before the end."""
    ds = track.ds_m
    v = np.sqrt(2.0 * np.maximum(paths[:, :-1], 0.0))
    cells = np.arange(track.n_cells)
    acc = np.diff(paths, axis=1) / ds
    tol = 1e-9
    ok = np.all(acc <= track.traction_accel(cells, v) + tol, axis=1)
    ok &= np.all(acc >= -track.braking_decel(cells, v) - tol, axis=1)
    ok &= np.all(paths[:, 1:-1] > ZERO_E, axis=1)
    return ok
