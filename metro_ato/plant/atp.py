"""Automatic train protection (ATP) of the plant: supervision of the true speed against the
EBI curve (paper Sec. 4.1, Fig. 7) and the emergency brake.

The EBI curve of `metro_ato.safety` is where a *generic* train must be given the emergency
brake so that it stays under the emergency braking curve, assuming the worst case of full
traction for `traction_cutoff_s`. Here the EBI curve itself must never be crossed, so the
ATP triggers earlier, by what the simulated train can still do after the trigger:

1. detection: the check runs on the state at the end of every step; the reaction starts with
   the next step;
2. traction cut-off: the ATP acts on the drive directly (a hard-wired safety loop, not the
   ATO's command path, so no transport delay T_d), the traction force decays with the
   actuator lag tau: at most F_trigger / m * tau more speed;
3. brake build-up (`brake_build_up_s` of the vehicle's emergency brake): the service brake in
   force at the trigger is held while the line pulls the train (at worst `-min g_line` of
   the next metres), for R = tau + t_build + 2 dt at most;
4. emergency brake: F_eb = m_true (1 + gamma_true) a_e(v), a_e the train's emergency
   deceleration (`Vehicle.emergency_deceleration_mps2`, never more than its braking envelope
   gives), held until standstill; then the ATP releases and the ATO may drive on.

During stages 1-3 the speed is bounded by v(t) <= v + F_t / m tau + a_c t with
a_c = -g_min - F_b / m (negative for a braking train; g_min the lowest line resistance within
the distance the train can cover), and the position by its integral. The ATP triggers when,
on any of `SUB_INTERVALS` pieces of [0, R], that bound reaches the smallest EBI over the
distance the train may have covered by the end of the piece, minus `atp_margin_mps` (the
same check with the train's own reaction figures defines the permitted speed that the
safety limit leaves the ATP, `metro_ato.safety.supervision`). Stage 4 decelerates at least as fast as the EBI curve falls in a braking
region (there the curve is the emergency braking curve shifted ahead, built with the same
a_e), so the speed stays under it; the property tests of tests/plant/test_atp.py check the
whole chain over random runs. Everything is tabulated once on the EBI grid (1 m): a quick
test against the smallest EBI over the longest reach decides most steps in a few float
operations, and only a train near the curve walks the pieces (a sparse table gives each
window minimum in two look-ups).
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

from mypy_extensions import mypyc_attr
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.safety.limits import SpeedCurve
from metro_ato.safety.supervision import SUB_INTERVALS, SparseMin, pair_min, window_cells


class AtpEvent(NamedTuple):
    """One emergency brake intervention: where and why it was triggered, and its end."""

    step: int               # plant step (since reset) after which the ATP triggered
    t_s: float              # plant time of the trigger (since reset)
    s_m: float
    v_mps: float            # true speed at the trigger
    ebi_mps: float          # EBI at s_m
    supervised_mps: float   # the smallest EBI over the reach of the piece that triggered
    peak_bound_mps: float   # the highest speed the train could still reach


def _shared(values: list[Any], pool: dict[Any, Any]) -> list[Any]:
    """`values` with every value that is in `pool` replaced by the pool's object (added if
    not): the levels of a `WindowMin` hold values of the level below, and sharing one float
    object per value takes 8 bytes per entry instead of 32. Zeros are left apart, keeping
    their sign. (Typed Any: compiled, a float would be unboxed and boxed again.)"""
    return [pool.setdefault(x, x) if x != 0.0 else x for x in values]


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class WindowMin:
    """min(values[first : last + 1]) by scalar look-ups (`SparseMin`'s tables as lists):
    `last` is clipped to `max_cells` past `first`, both to the samples."""

    __slots__ = ("levels", "log2", "last", "max_cells")

    def __init__(self, values: np.ndarray, max_cells: int) -> None:
        pool: dict[Any, Any] = {}
        self.levels: list[list[float]] = [_shared(level.tolist(), pool)
                                          for level in SparseMin(values, max_cells + 1).levels]
        self.log2 = [0, 0] + [int(math.floor(math.log2(w))) for w in range(2, max_cells + 2)]
        self.last = len(values) - 1
        self.max_cells = max_cells

    def minimum(self, first: int, last: int) -> float:
        if first > self.last:
            first = self.last
        if last > first + self.max_cells:
            last = first + self.max_cells
        if last > self.last:
            last = self.last
        if last < first:
            last = first
        j = self.log2[last - first + 1]
        table = self.levels[j]
        a, b = table[first], table[last - (1 << j) + 1]
        return a if a < b else b


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class AtpTables:
    """Supervision tables of one (true) train on one line: the EBI and the line pull as
    sparse tables of window minima, the minima over the longest reach per grid cell for the
    quick test, and the reaction constants."""

    def __init__(self, vehicle: Vehicle, line: Line, ebi: SpeedCurve, static_n,
                 effective_mass_kg: float, lag_s: float, dt_s: float,
                 margin_mps: float) -> None:
        s = np.asarray(ebi.s_m, dtype=float)
        v = np.asarray(ebi.v_mps, dtype=float)
        self.step_m = float(s[1] - s[0])
        self.inv_step = 1.0 / self.step_m
        brake = vehicle.emergency_brake
        self.build_up_s = brake.brake_build_up_s
        self.margin_mps = margin_mps
        reaction_s = dt_s + lag_s + brake.brake_build_up_s + dt_s
        self.reaction_s = reaction_s  # how long the line may pull before the brake acts
        # A train whose speed bound stays under the highest EBI covers at most this many
        # cells during the reaction; one whose bound goes above it is braked anyway.
        cells = window_cells(float(np.max(v)), reaction_s, self.step_m)
        self.max_cells = cells
        # The EBI between grid points: the smaller neighbour (as SpeedCurve.at reads it).
        ebi_pair = pair_min(v)
        ahead = _min_ahead(ebi_pair, cells)
        self.ebi_ahead = ahead.tolist()
        self.trigger_mps = (ahead - margin_mps).tolist()  # quick test: under it, no brake
        self.ebi = v.tolist()
        # Line resistance per unit effective mass (gradient + curves; < 0 pulls the train
        # on), the lower side between grid points.
        resistance = pair_min(np.asarray([static_n(x) for x in s]) / effective_mass_kg)
        self.pull_min = _min_ahead(resistance, cells).tolist()  # over the longest reach
        self._ebi_window = WindowMin(ebi_pair, cells)
        self._res_window = WindowMin(resistance, cells)
        self.last = len(s) - 1
        speeds = np.linspace(0.0, vehicle.max_speed_mps * 1.2 + 1.0, 512)
        self._eb_speeds_step = float(speeds[1])
        self._eb_decel = vehicle.emergency_deceleration_mps2(speeds).tolist()

    def cell(self, s_m: float) -> int:
        k = int(s_m * self.inv_step) if s_m > 0.0 else 0
        return k if k < self.last else self.last

    def ebi_min(self, first: int, last: int) -> float:
        """The smallest EBI between grid cells `first` and `last` (both included)."""
        return self._ebi_window.minimum(first, last)

    def reaction_crossing(self, cell: int, s_m: float, v_mps: float, traction_gain_mps: float,
                          held_brake_mps2: float) -> float:
        """The smallest EBI the speed bound of the reaction reaches (module docstring), or
        -1 when it stays under the curve. The bound is v + traction_gain + a_c t with
        a_c = -min(line resistance over the reach) - the held service brake."""
        R = self.reaction_s
        v0 = v_mps + traction_gain_mps
        far = -self.pull_min[cell] - held_brake_mps2  # a_c over the longest reach
        reach_max = (v0 + (far * R if far > 0.0 else 0.0)) * R
        x = s_m + reach_max
        a_c = -self._res_window.minimum(
            cell, int(x * self.inv_step) + 1 if x > 0.0 else 0) - held_brake_mps2
        h = R / SUB_INTERVALS
        reach = 0.0
        margin = self.margin_mps
        for j in range(SUB_INTERVALS):
            v_hi = v0 + a_c * (h * (j + 1) if a_c > 0.0 else h * j)
            if v_hi <= 0.0:
                return -1.0  # stopped before the brake acts: it cannot reach anything further
            reach += v_hi * h
            x = s_m + reach
            supervised = self.ebi_min(cell, int(x * self.inv_step) if x > 0.0 else 0)
            if v_hi >= supervised - margin:
                return supervised
        return -1.0

    def eb_deceleration(self, v_mps: float) -> float:
        """a_e(v) of the vehicle's emergency brake [m/s^2] (step table, the lower side)."""
        i = int(v_mps / self._eb_speeds_step) if v_mps > 0.0 else 0
        table = self._eb_decel
        if i >= len(table) - 1:
            return table[-1]
        return min(table[i], table[i + 1])


def _min_ahead(values: np.ndarray, cells: int) -> np.ndarray:
    """out[k] = min(values[k : k + cells + 1]); the last value holds past the end."""
    padded = np.append(values, np.full(cells, values[-1]))
    return sliding_window_view(padded, cells + 1).min(axis=1)
