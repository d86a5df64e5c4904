"""Coast-mode profile model: decision vector -> driving modes -> profile (paper Sec. 4.2).

Decision vector u in [0, 1]^D (every method searches the unit cube). Its sections are the
speed-limit sections of the line, each split where the gradient changes by at least
`GRADE_SPLIT_MPS2` (as an acceleration, m/s^2; at a step, and with `SPLIT_WINDOW` also
between the means of a piece's length on either side) and at the foot of a valley at least
`VALLEY_J_PER_KG` deep (a descent the train can coast down, then a climb it drives up) into
pieces of at least `MIN_PIECE_M` (`Encoding.for_track`): S pieces, each with its own cruise
speed and coast point.
  * u[0:S]      cruise speed of each piece i: v_i = (0.3 + 0.7 u) top_i (top of its section)
  * u[S:2S]     coast start in piece i at fraction u of the piece (u >= 0.999: no coast); the
                cell holding the coast point is driven up to it and coasted after it (its
                acceleration the blend of the two), so the profile moves continuously with u
  * u[2S:2S+H]  coast strategy at each of the H high-to-low limit changes (Fig. 10):
                u < 0.5 -> x1: the coast ends at the lower-limit section and the train then
                drives to that section's cruise speed (coasting down to it if faster);
                u >= 0.5 -> x2: the coast goes on across the change until the braking curve.
  * u[-1]       the jerk limit of the mode transitions, j = 0.3 + 1.2 u m/s^3.

Driving law per grid cell (`driving_law.drive`, compiled, one candidate after another):
  drive towards v_i: a = min(a_trac, sqrt(2 j (v_i - v))) when slower; when faster the train
  coasts (a = -R / m_eff; with NO_CRUISE_BRAKING, else it brakes with -min(d_s, sqrt(2 j
  (v - v_i)))): braking below the limit only wastes energy, braking is left to the braking
  curve and its look-ahead, which do brake jerk-limited; coast: a = -R / m_eff;
  never above a_curve + sqrt(2 j (v_curve - v)) so the train meets the service braking curve
  (`braking_margin` of F_b,max, down to every limit drop and the stop) with jerk j; then the
  jerk limit |a_k - a_{k-1}| <= j dt and the envelopes; finally E_{k+1} is clamped under the
  service curve, so the profile never crosses the cap and stops at the end. Where the curve
ahead ends on a lower limit (a plateau, not the stop) and the constant deceleration that meets
it there is within one cell's jerk step (j dt), that deceleration is allowed as well: a train
slightly above a small limit drop brakes gently onto it instead of following the curve's
slope down and driving back up. Driving, and
  coasting where the curve ahead bends down (its slope steeper by BEND_MPS2), the
  acceleration is also capped by the approach (with jerk j) to the curve's speed a
  braking-onset time (d / j) ahead, so a train riding a limit, or carried up to it by a
  descent, starts braking before the curve bends down instead of at the bend.
The jerk limit is part of the decoding: instant mode switches would give unbounded jerk. The
jerk of the result is measured afterwards and penalised (Eq. 17) where it exceeds the limit.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from metro_ato.planning.driving_law import CellLaw, drive
from metro_ato.planning.problem import TABLE_STEP_MPS, PlanningProblem, Track

CRUISE_LOW_FRACTION = 0.3
NO_COAST = 0.999
JERK_RANGE_MPS3 = (0.3, 1.5)
MIN_TIME_ACCEL = 0.05        # [m/s^2] floor of the cell-time estimate's acceleration
MIN_E = 0.5 * 0.05 ** 2      # below 5 cm/s inside the interval the candidate has stalled
GRADE_SPLIT_MPS2 = 0.08      # a gradient change of at least this (about 8 per mille) splits
NO_CRUISE_BRAKING = True     # faster than the cruise speed: coast (False: brake to it)
MIN_PIECE_M = 200.0          # ... where both pieces are at least this long
SPLIT_WINDOW = False         # True: also between the means of MIN_PIECE_M on either side
VALLEY_J_PER_KG = 20.0       # ... and at the foot of a valley this deep on both sides
BEND_MPS2 = 0.2              # the curve ahead bends down: its slope steeper by at least this


@dataclass(frozen=True)
class Encoding:
    """Layout of the decision vector for one track: its pieces (speed-limit sections split at
    large gradient changes) and the pieces followed by a lower limit."""

    pieces: tuple[tuple[int, int, float], ...]   # (first cell, end cell, top cap [m/s])
    drops: tuple[int, ...]   # pieces followed by a lower limit (the H strategy genes)

    @classmethod
    def for_track(cls, track: Track) -> "Encoding":
        """The pieces of `track` with the module's GRADE_SPLIT_MPS2, VALLEY_J_PER_KG and
        MIN_PIECE_M."""
        min_cells = max(1, round(MIN_PIECE_M / track.ds_m))
        pieces = []
        for a, b, top in track.sections:
            for c, d in _split_at_grades(track.static, a, b, GRADE_SPLIT_MPS2, min_cells):
                pieces += [(e, f, top) for e, f in _split_at_valleys(
                    track.static, c, d, track.ds_m, VALLEY_J_PER_KG, min_cells)]
        drops = tuple(i for i in range(len(pieces) - 1)
                      if pieces[i + 1][2] < pieces[i][2] - 1e-6)
        return cls(tuple(pieces), drops)

    @property
    def n_pieces(self) -> int:
        return len(self.pieces)

    @property
    def dim(self) -> int:
        return 2 * self.n_pieces + len(self.drops) + 1


def _split_at_grades(static: np.ndarray, a: int, b: int, step_mps2: float,
                     min_cells: int) -> list[tuple[int, int]]:
    """Cells [a, b) cut where the line resistance per mass changes by >= step_mps2 between
    neighbouring cells, and with SPLIT_WINDOW also between the means of the min_cells cells
    on either side of a cell boundary (a gradient that turns in small steps, a descent into a
    climb); largest changes first, keeping every piece >= min_cells long."""
    seg = np.asarray(static[a:b], dtype=float)
    change = np.abs(np.diff(seg))               # at the boundary before cell a + 1 + j
    if SPLIT_WINDOW and len(seg) > 1:
        total = np.concatenate([[0.0], np.cumsum(seg)])
        at = np.arange(1, len(seg))
        lo, hi = np.maximum(at - min_cells, 0), np.minimum(at + min_cells, len(seg))
        change = np.maximum(change, np.abs((total[hi] - total[at]) / (hi - at)
                                           - (total[at] - total[lo]) / (at - lo)))
    cuts = [a, b]
    for j in np.argsort(-change, kind="stable"):
        if change[j] < step_mps2:
            break
        c = a + int(j) + 1
        k = int(np.searchsorted(cuts, c))
        if c - cuts[k - 1] >= min_cells and cuts[k] - c >= min_cells:
            cuts.insert(k, c)
    return list(zip(cuts[:-1], cuts[1:]))


def _split_at_valleys(static: np.ndarray, a: int, b: int, ds_m: float, depth_j_per_kg: float,
                      min_cells: int) -> list[tuple[int, int]]:
    """Cells [a, b) cut at the foot of each valley of the static resistance's work W(s) =
    integral of R_static / m ds (a descent steeper than the rolling resistance, then a climb),
    where W falls by at least `depth_j_per_kg` before the foot and rises as much after it, so
    that a train can coast down to the foot and drive up from it; every piece >= min_cells
    (none with a depth of 0)."""
    if depth_j_per_kg <= 0.0 or b - a < 2 * min_cells:
        return [(a, b)]
    work = np.concatenate([[0.0], np.cumsum(static[a:b]) * ds_m])   # at cell boundaries
    inner = np.arange(min_cells, b - a - min_cells + 1)
    foot = int(inner[np.argmin(work[inner])])
    if min(np.max(work[:foot + 1]), np.max(work[foot:])) - work[foot] < depth_j_per_kg:
        return [(a, b)]
    c = a + foot
    return (_split_at_valleys(static, a, c, ds_m, depth_j_per_kg, min_cells)
            + _split_at_valleys(static, c, b, ds_m, depth_j_per_kg, min_cells))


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


def _parameters(enc: Encoding, u: np.ndarray):
    p = u.shape[0]
    s_count = enc.n_pieces
    tops = np.array([top for _, _, top in enc.pieces])
    starts = np.array([a for a, _, _ in enc.pieces], dtype=float)
    ends = np.array([b for _, b, _ in enc.pieces], dtype=float)
    target = (CRUISE_LOW_FRACTION + (1.0 - CRUISE_LOW_FRACTION) * u[:, :s_count]) * tops
    frac = u[:, s_count:2 * s_count]
    coast_cell = np.where(frac >= NO_COAST, np.inf, starts + frac * (ends - starts))
    x2 = np.zeros((p, s_count), dtype=bool)
    for g, sec in enumerate(enc.drops):
        x2[:, sec] = u[:, 2 * s_count + g] >= 0.5
    lo, hi = JERK_RANGE_MPS3
    jerk = lo + (hi - lo) * u[:, -1]
    return target, coast_cell, x2, jerk


@dataclass(frozen=True, eq=False)
class CellTables:
    """What the decoder reads of one track, built once per track (`cell_tables`): the
    encoding and the driving law's per-cell tables (`driving_law.CellLaw`)."""

    enc: Encoding
    law: CellLaw

    @classmethod
    def for_track(cls, track: Track) -> "CellTables":
        """The tables of `track`, with the module's constants."""
        n, ds = track.n_cells, track.ds_m
        enc = Encoding.for_track(track)
        piece_of = [0] * n
        drop_end = [False] * n
        for i, (a, b, _) in enumerate(enc.pieces):
            piece_of[a:b] = [i] * (b - a)
            drop_end[b - 1] = i in enc.drops
        curve = track.service_curve_e
        plateau_e, plateau_inv_m = _plateaus(curve, ds)
        brake_decel = float(np.median(track.braking_decel(np.arange(n), track.cap_mps[:-1])))
        law = CellLaw(
            ds_m=ds, speed_step_mps=TABLE_STEP_MPS, trac=track.trac_tab.tolist(),
            neg_brake=(-track.brake_tab).tolist(), neg_davis=(-track.davis_tab).tolist(),
            piece_of=piece_of, drop_end=drop_end, static=track.static.tolist(),
            quad=track.quad.tolist() if np.any(track.quad != 0.0) else None,
            curve_e=curve.tolist(), curve_v=np.sqrt(2.0 * curve).tolist(),
            slope=(np.diff(curve) / ds).tolist(), plateau_e=plateau_e,
            plateau_inv_m=plateau_inv_m,
            a_max_mps2=math.inf if track.a_max is None else float(track.a_max),
            d_max_mps2=math.inf if track.d_max is None else float(track.d_max),
            brake_decel_mps2=brake_decel, bend_mps2=BEND_MPS2, min_accel_mps2=MIN_TIME_ACCEL,
            min_e=MIN_E, coast_when_faster=NO_CRUISE_BRAKING)
        return cls(enc=enc, law=law)


_CELL_TABLES: "weakref.WeakKeyDictionary[Track, CellTables]" = weakref.WeakKeyDictionary()


def clear_cell_tables() -> None:
    """Forget every track's `CellTables` (after changing the module's encoding constants)."""
    _CELL_TABLES.clear()


def cell_tables(track: Track) -> CellTables:
    """The decoder's `CellTables` of `track`, built on first use and kept with the track."""
    tables = _CELL_TABLES.get(track)
    if tables is None:
        tables = _CELL_TABLES[track] = CellTables.for_track(track)
    return tables


def decode(problem: PlanningProblem, u: np.ndarray, modes: bool = False):
    """Decode a population u (P, D) into profiles; with `modes`, also the driving mode of
    every cell (P, n) as `metro_ato.sim.Mode` values. The driving law runs in
    `driving_law.drive`, candidate by candidate."""
    track = problem.track
    cells = cell_tables(track)
    u = np.atleast_2d(np.clip(np.asarray(u, dtype=float), 0.0, 1.0))
    target, coast_cell, x2, jerk = _parameters(cells.enc, u)
    p, n = u.shape[0], track.n_cells
    e, a, mode = drive(cells.law, 0.5 * problem.start_speed_mps ** 2,
                       float(problem.braking_margin), target.tolist(), coast_cell.tolist(),
                       x2.tolist(), jerk.tolist(), modes)
    e_all = np.fromiter(e, dtype=float, count=p * (n + 1)).reshape(n + 1, p).T
    batch = _summarise(track, e_all, np.fromiter(a, dtype=float, count=p * n).reshape(n, p).T)
    if modes:
        return batch, np.array(mode, dtype=np.int8).reshape(n, p).T
    return batch


def _plateaus(curve: np.ndarray, ds: float) -> tuple[list[float], list[float]]:
    """For each cell k, the level E of the plateau the braking curve descends to from point k
    and 1 / (its distance from k) [1/m]; 0 where the curve does not descend over the cell or
    descends to the stop."""
    n = len(curve) - 1
    end = np.arange(n + 1)
    for j in range(n - 1, -1, -1):
        if curve[j + 1] < curve[j] - 1e-9:
            end[j] = end[j + 1]
    cells = np.arange(n)
    reach = end[:-1]
    descends = (reach > cells) & (reach < n)
    inv = np.where(descends, 1.0 / (np.maximum(reach - cells, 1) * ds), 0.0)
    return curve[reach].tolist(), inv.tolist()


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
