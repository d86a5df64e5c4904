"""The room the ATP needs below the EBI curve (not in the paper; docs/MODEL.md, safety).

The plant's ATP (`metro_ato.plant.atp`) keeps the true speed under the EBI curve: it brakes
as soon as what the train can still gain before its emergency brake acts would take it
there. A plan that runs on the EBI therefore makes it brake. The permitted speed P(s) is the
highest speed at which a train that neither drives nor brakes is left alone by that check,
run with the train's own reaction figures (t_r = traction cut-off + brake build-up, the EBI's
stages 1-2). On the reaction's pieces [t_j, t_j+1] (j < SUB_INTERVALS) the speed is bounded
by v + a_c t_j+1 (a_c > 0) or v + a_c t_j (a_c <= 0), a_c the steepest downhill pull within
the distance the train can cover, and the position by the integral of that bound; the check
passes when every piece's bound stays under the smallest EBI up to its reach. A train under P
that is braking, or whose traction gain F_t / m tau fits in the plan's speed margin, is
therefore never braked by the ATP (tau + 2 dt <= the traction cut-off).

`SparseMin` gives the minimum of a sampled curve over many windows at once (a sparse table);
the ATP keeps the same tables as lists for its scalar look-ups.
"""
from __future__ import annotations

import math

import numpy as np

from metro_ato.model.dynamics import gradient_force_n
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.safety.bisect import largest_passing_speed

SUB_INTERVALS = 8  # pieces of the ATP's reaction on which the speed bound is checked


class SparseMin:
    """min(values[first : last + 1]) for arrays of windows of up to `max_width` samples."""

    def __init__(self, values: np.ndarray, max_width: int) -> None:
        self.levels = [np.asarray(values, dtype=float)]
        while (1 << len(self.levels)) <= max_width:
            prev, half = self.levels[-1], 1 << (len(self.levels) - 1)
            self.levels.append(np.minimum(prev, np.append(prev[half:], np.full(half, prev[-1]))))
        self.n = len(values)

    def query(self, first: np.ndarray, last: np.ndarray) -> np.ndarray:
        """Window minima; indices are clipped to the array, `last` to at least `first`."""
        first = np.clip(np.asarray(first, dtype=np.int64), 0, self.n - 1)
        last = np.clip(np.asarray(last, dtype=np.int64), first, self.n - 1)
        width = last - first + 1
        k = np.minimum(np.floor(np.log2(width)).astype(np.int64), len(self.levels) - 1)
        out = np.empty(len(first))
        for j, table in enumerate(self.levels):
            at = k == j
            if np.any(at):
                # widths beyond the table's reach use the top level twice (a smaller window)
                out[at] = np.minimum(table[first[at]],
                                     table[np.maximum(last[at] - (1 << j) + 1, first[at])])
        return out


def pair_min(values: np.ndarray) -> np.ndarray:
    """min(values[k], values[k + 1]): a sampled curve between its samples, the lower side."""
    return np.minimum(values, np.append(values[1:], values[-1]))


def window_cells(top_mps: float, reaction_s: float, step_m: float) -> int:
    """Cells a train under `top_mps` can cover during the reaction (plus two of slack)."""
    return int(math.ceil((top_mps * reaction_s + 2.0 * step_m) / step_m)) + 1


def permitted_limit(vehicle: Vehicle, line: Line, grid: np.ndarray, ebi: np.ndarray,
                    iterations: int) -> np.ndarray:
    """P(s) on `grid` (module docstring), by bisection at every grid point at once."""
    brake = vehicle.emergency_brake
    reaction_s = brake.traction_cutoff_s + brake.brake_build_up_s
    if reaction_s <= 0.0:
        return ebi.copy()
    step = float(grid[1] - grid[0])
    inv_step = 1.0 / step
    cells = window_cells(float(np.max(ebi)), reaction_s, step)
    ebi_min = SparseMin(pair_min(ebi), cells + 1)
    # Line pull per unit effective mass, > 0 downhill; the steeper side between samples.
    pull = -gradient_force_n(vehicle, line, grid) / vehicle.effective_mass_kg
    neg_pull = SparseMin(pair_min(-pull), cells + 1)
    index = np.arange(len(grid))
    pull_far = np.maximum(-neg_pull.query(index, index + cells), 0.0)
    h = reaction_s / SUB_INTERVALS

    def passes(v0: np.ndarray) -> np.ndarray:
        reach_max = (v0 + pull_far * reaction_s) * reaction_s
        a_c = -neg_pull.query(index, index + np.ceil(reach_max * inv_step).astype(np.int64))
        ok = np.ones(len(grid), dtype=bool)
        reach = np.zeros(len(grid))
        for j in range(SUB_INTERVALS):
            v_hi = v0 + a_c * np.where(a_c > 0.0, h * (j + 1), h * j)
            moving = v_hi > 0.0
            reach = reach + np.where(moving, v_hi, 0.0) * h
            last = ((grid + reach) * inv_step).astype(np.int64)
            ok &= ~moving | (v_hi < ebi_min.query(index, last))
        return ok

    return largest_passing_speed(passes, ebi, iterations)
