"""The coast-mode decoder's driving law, one candidate at a time and cell by cell (compiled
with mypyc, metro_ato/_compiled.py).

The law itself, its symbols and why each bound is there: `metro_ato.planning.decoding`,
which builds the per-cell tables (`CellLaw`) and the candidates' parameters and sums the
results. The cells of a candidate follow each other, and a population of a few dozen is too
small for numpy to pay off across candidates (each array operation costs about a microsecond
whatever its length), while the compiled scalar loop costs a few nanoseconds per operation
(BENCHMARKS.md, decoder). Compiled and interpreted, the profiles are bit-identical
(tests/control/test_compiled.py).
"""
from __future__ import annotations

import math

# The codes of `metro_ato.sim.Mode`, as plain ints for the compiled loop (tested equal).
TRACTION, CRUISE, COAST, BRAKE = 0, 1, 2, 3


class CellLaw:
    """What the law reads per grid cell of one track, as plain floats (`decoding.cell_tables`
    builds it once per track). Accelerations in m/s^2, E = v^2 / 2 in m^2/s^2."""

    def __init__(self, ds_m: float, speed_step_mps: float, trac: list[float],
                 neg_brake: list[float], neg_davis: list[float], piece_of: list[int],
                 drop_end: list[bool], static: list[float], quad: list[float] | None,
                 curve_e: list[float], curve_v: list[float], slope: list[float],
                 plateau_e: list[float], plateau_inv_m: list[float], a_max_mps2: float,
                 d_max_mps2: float,
                 brake_decel_mps2: float, bend_mps2: float, min_accel_mps2: float,
                 min_e: float, coast_when_faster: bool) -> None:
        self.n_cells = len(piece_of)
        self.ds_m = ds_m
        self.inv_step = 1.0 / speed_step_mps
        self.trac, self.neg_brake, self.neg_davis = trac, neg_brake, neg_davis   # by speed
        self.piece_of, self.drop_end = piece_of, drop_end
        self.static = static                  # line resistance per unit mass of each cell
        self.quad = quad                      # its v^2 coefficient (None: zero everywhere)
        self.curve_e = curve_e                # the service braking curve's E at the points
        self.curve_v = curve_v                # ... and its speed
        self.slope = slope                    # dE/ds of the curve over each cell
        self.plateau_e, self.plateau_inv_m = plateau_e, plateau_inv_m
        self.a_max_mps2 = a_max_mps2          # inf: no limit of the data
        self.neg_d_max_mps2 = -d_max_mps2
        self.brake_decel_mps2 = brake_decel_mps2
        self.bend_mps2 = bend_mps2
        self.min_accel_mps2 = min_accel_mps2
        self.min_e = min_e
        self.coast_when_faster = coast_when_faster   # False: brake to the cruise speed


def drive(law: CellLaw, start_e: float, share: float,
          target: list[list[float]], coast_cell: list[list[float]], x2: list[list[bool]],
          jerk: list[float], want_modes: bool) -> tuple[list[float], list[float], list[int]]:
    """E at the n + 1 grid points, the acceleration and (with `want_modes`) the mode of the n
    cells of every candidate, cell-major: point or cell k of candidate i at k P + i, P the
    number of candidates (numpy then sums a candidate's cells in a fixed order, whatever the
    population, so a search reproduces bit for bit). Per candidate i: `target[i]` the cruise
    speed and `coast_cell[i]` the coast point (cells, inf: none) of each piece, `x2[i]` its
    strategy at a following lower limit, `jerk[i]` the jerk limit."""
    n, ds = law.n_cells, law.ds_m
    inv_ds, two_ds = 1.0 / ds, 2.0 * ds
    inv_step = law.inv_step
    trac_of, neg_brake_of, neg_davis_of = law.trac, law.neg_brake, law.neg_davis
    piece_of, drop_end, static, quad = law.piece_of, law.drop_end, law.static, law.quad
    curve_e, curve_v, slope = law.curve_e, law.curve_v, law.slope
    plateau_e, plateau_inv_m = law.plateau_e, law.plateau_inv_m
    a_max, neg_d_max = law.a_max_mps2, law.neg_d_max_mps2
    min_accel, min_e, bend = law.min_accel_mps2, law.min_e, law.bend_mps2
    coast_when_faster = law.coast_when_faster
    last_v, last_slope = n, n - 1      # the look-ahead stays on the last point past the end
    p = len(jerk)
    e_out = [0.0] * (p * (n + 1))
    a_out = [0.0] * (p * n)
    modes = [0] * (p * n) if want_modes else []
    for i in range(p):
        j = jerk[i]
        two_j = 2.0 * j
        look_cells = law.brake_decel_mps2 / j / ds
        tgt, coast_at, strategy = target[i], coast_cell[i], x2[i]
        e = start_e
        a_prev = 0.0
        persist = False     # a coast carried on across a limit drop (strategy x2)
        e_out[i] = e
        for k in range(n):
            sec = piece_of[k]
            v = math.sqrt(e + e)
            # Nearest table entry (0.01 m/s apart): interpolating would double the cost.
            # (v <= the cap <= the top speed, inside the table by construction.)
            at = int(v * inv_step + 0.5)
            line_r = static[k] if quad is None else static[k] + quad[k] * v * v
            neg_resist = neg_davis_of[at] - line_r          # -R
            a_tr = trac_of[at] - line_r
            if a_max < a_tr:
                a_tr = a_max
            neg_d_br = neg_brake_of[at] - line_r            # -d (full braking)
            if neg_d_br < neg_d_max:
                neg_d_br = neg_d_max
            if neg_resist < neg_d_br:
                neg_d_br = neg_resist
            neg_d_srv = neg_resist - share * (neg_resist - neg_d_br)   # -d_s (service share)
            # The cell's time at full traction: a lower estimate of its time, so the jerk
            # limit |a_k - a_{k-1}| <= j dt is kept, and at low speed the estimate stays
            # finite (from standstill the first cell takes sqrt(2 ds / a), not ds / v).
            traction = a_tr if a_tr > min_accel else min_accel
            dt = two_ds / (v + math.sqrt(v * v + two_ds * traction))
            jdt = j * dt
            jdt2 = jdt * jdt
            # Look ahead along the curve by the time a jerk-limited brake onset takes, so a
            # train riding a limit starts braking before the curve bends down, not at the bend.
            look = int(v * look_cells)
            # Largest x with x dt + x^2 / (2 j) <= |err|: meets the speed with a = 0 at jerk j.
            err = tgt[sec] - v
            drive_a = math.copysign(math.sqrt(jdt2 + two_j * abs(err)) - jdt, err)
            if drive_a < neg_d_srv:
                drive_a = neg_d_srv
            if coast_when_faster and drive_a < neg_resist:   # faster than the cruise speed
                drive_a = neg_resist
            err = curve_v[min(k + look, last_v)] - v
            onset = math.copysign(math.sqrt(jdt2 + two_j * abs(err)) - jdt, err)
            if onset < neg_d_srv:
                onset = neg_d_srv
            if onset < drive_a:
                drive_a = onset
            if a_tr < drive_a:                 # driving: the look-ahead always
                drive_a = a_tr
            # Share of the cell coasted: 1 from the coast point on, the part after it in the
            # cell that holds it, so the profile moves continuously with the coast gene.
            coasted = (k + 1.0) - coast_at[sec]
            coasted = 0.0 if not coasted > 0.0 else (1.0 if coasted > 1.0 else coasted)
            if persist:
                coasted = 1.0
            want = drive_a + coasted * (neg_resist - drive_a)
            # Coasting: the look-ahead where the curve ahead bends down (a coast that a descent
            # carries up to a limit starts braking before the bend); on a curve that descends
            # evenly (to the stop) `follow` meets it.
            if slope[min(k + look, last_slope)] < slope[k] - bend and onset < want:
                want = onset
            # Meet the service curve with jerk j, or brake gently onto a plateau just below.
            gap = curve_v[k] - v
            follow = math.sqrt(jdt2 + two_j * (gap if gap > 0.0 else 0.0)) + (slope[k] - jdt)
            if plateau_inv_m[k] > 0.0:
                onto = (plateau_e[k] - e) * plateau_inv_m[k]
                if onto >= -jdt and onto > follow:
                    follow = onto
            if follow < want:
                want = follow
            acc = want if want > a_prev - jdt else a_prev - jdt   # the jerk limit, the envelopes
            if acc > a_prev + jdt:
                acc = a_prev + jdt
            if acc < neg_d_br:
                acc = neg_d_br
            if acc > a_tr:
                acc = a_tr
            e_next = e + ds * acc
            if e_next > curve_e[k + 1]:
                e_next = curve_e[k + 1]
            if k < n - 1 and e_next < min_e:
                e_next = min_e
            acc = (e_next - e) * inv_ds
            e_out[(k + 1) * p + i] = e_next
            a_out[k * p + i] = acc
            if want_modes:
                force = acc - neg_resist
                if force > 1e-6:
                    modes[k * p + i] = TRACTION if acc > 1e-4 else CRUISE
                else:
                    modes[k * p + i] = BRAKE if force < -1e-6 else COAST
            if drop_end[k] and coasted > 0.0 and strategy[sec]:
                persist = True
            if persist and not e_next < curve_e[k + 1] - 1e-9:   # the curve ends a coast
                persist = False
            a_prev = acc
            e = e_next
    return e_out, a_out, modes
