"""EBI curve, warning speed limit and safety speed limit (paper Sec. 4.1, Fig. 7-9).

1. Fixed limit V_L(s): the line's speed limits.
2. EBD(s): the emergency braking curve, the highest speed from which the emergency brake
   (stage 3, at the train's a_e(v) = `Vehicle.emergency_deceleration_mps2`, never more than
   its braking envelope gives) keeps the train under V_L everywhere ahead (backward
   integration from every limit drop).
3. EBI(s) (Fig. 7): the highest speed v at s such that, when the emergency brake is commanded
   there, stage 1 (full traction for `traction_cutoff_s`) and stage 2 (coasting for
   `brake_build_up_s`) keep v <= EBD, after which stage 3 follows EBD. Stages 1-2 ignore the
   Davis resistance (it only helps), gradients count with their sign.
4. Permitted speed P(s) (not in the paper, `metro_ato.safety.supervision`): the EBI less the
   room the ATP needs, so that a train on P is not braked by it: what the line can add during
   the ATP's reaction (stages 1-2 again) and the distance covered meanwhile.
5. Warning limit (Fig. 8): the single mass point ignores the train length, so every point of
   the EBI is held for one train length before and after, min EBI on [s - L, s + L] (a
   higher limit thus starts once the whole train has passed the lower zone and a lower limit
   is met one train length early), and the warning limit is the lower of that and P:
   W(s) = min(min EBI on [s - L, s + L], P(s)).
6. Safety limit = W: every profile must stay under it.
All curves are sampled on a uniform grid; `SpeedCurve.at` reads the smaller neighbour, so a
sampled curve never reads above the true one at a step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.ndimage import minimum_filter1d

from metro_ato.errors import require
from metro_ato.model.dynamics import gradient_force_n
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.safety.bisect import largest_passing_speed
from metro_ato.safety.supervision import permitted_limit

LIMITS_CACHE_SIZE = 64    # sections whose safety limits are kept (`section_limits`)


@dataclass(frozen=True)
class SpeedCurve:
    """A speed limit sampled on an increasing grid; conservative read-out between samples."""

    s_m: np.ndarray
    v_mps: np.ndarray

    def at(self, position_m: ArrayLike) -> np.ndarray:
        s = np.asarray(position_m, dtype=float)
        k = np.clip(np.searchsorted(self.s_m, s, side="right") - 1, 0, len(self.s_m) - 2)
        on_grid = np.isclose(s, self.s_m[k], rtol=0.0, atol=1e-9)
        pair_min = np.minimum(self.v_mps[k], self.v_mps[k + 1])
        return np.where(on_grid, self.v_mps[k], pair_min)

    def part(self, start_m: float, end_m: float) -> "SpeedCurve":
        """The curve on [start_m, end_m] re-based to start_m = 0: the samples that bracket
        it, so `at` reads there what it reads on this curve."""
        lo = max(int(np.searchsorted(self.s_m, start_m, side="right")) - 1, 0)
        hi = min(int(np.searchsorted(self.s_m, end_m, side="left")), len(self.s_m) - 1)
        hi = max(hi, lo + 1)
        return SpeedCurve(self.s_m[lo:hi + 1] - start_m, self.v_mps[lo:hi + 1])


@dataclass(frozen=True)
class SafetyLimits:
    """The speed curves of the safety model: V_L, EBD, EBI, permitted and warning (Sec. 2.2)."""
    fixed: SpeedCurve       # V_L
    emergency_braking: SpeedCurve  # EBD
    ebi: SpeedCurve         # EBI
    permitted: SpeedCurve   # P: the EBI less the ATP's room (metro_ato.safety.supervision)
    warning: SpeedCurve     # W: the EBI with the train-length buffers, at most P
    train_length_m: float

    @property
    def safety(self) -> SpeedCurve:
        """The limit every profile must stay under (= the warning limit)."""
        return self.warning

    def part(self, start_m: float, end_m: float) -> "SafetyLimits":
        """Every curve on [start_m, end_m], re-based to 0 (`SpeedCurve.part`): the limits of
        part of the line as the whole line's limits read them (the train-length buffers
        still see the line behind start_m)."""
        return SafetyLimits(fixed=self.fixed.part(start_m, end_m),
                            emergency_braking=self.emergency_braking.part(start_m, end_m),
                            ebi=self.ebi.part(start_m, end_m),
                            permitted=self.permitted.part(start_m, end_m),
                            warning=self.warning.part(start_m, end_m),
                            train_length_m=self.train_length_m)


def _fixed_limit_on_grid(line: Line, grid: np.ndarray) -> np.ndarray:
    """V_L at grid points, taking the smaller side where a limit changes inside a cell."""
    upper = np.append(grid[1:], grid[-1])
    lower = np.insert(grid[:-1], 0, grid[0])
    left = line.speed_limits_mps.minimum_over(grid, upper)
    right = line.speed_limits_mps.minimum_over(lower, grid)
    return np.minimum(left, right)


def braking_curve(grid: np.ndarray, ceiling: np.ndarray,
                  deceleration: Callable[[int, float], float]) -> np.ndarray:
    """min(ceiling, the braking curve of every point ahead), by backward integration of
    d(v^2/2)/ds = -d: `deceleration(k, v)` is what cell k (grid[k] to grid[k + 1]) gives at
    speeds up to v, read at the upper end of the cell's speeds, found in two passes; where it
    is <= 0 (a downhill steeper than the brake) nothing can be gained."""
    edges = grid.tolist()
    out = ceiling.tolist()
    for k in range(len(out) - 2, -1, -1):
        ds = edges[k + 1] - edges[k]
        v_next = out[k + 1] if out[k + 1] > 0.0 else 0.0
        reachable = v_next
        for _ in range(2):
            decel = deceleration(k, reachable)
            if decel <= 0.0:
                reachable = v_next
                break
            reachable = math.sqrt(v_next * v_next + 2.0 * decel * ds)
        if reachable < out[k]:
            out[k] = reachable
    return np.asarray(out)


def _emergency_braking_curve(vehicle: Vehicle, line: Line, grid: np.ndarray,
                             fixed: np.ndarray) -> np.ndarray:
    """EBD by backward integration of the emergency brake, d(v^2/2)/ds = -(a_e + g_eff), with
    a_e(v) = `Vehicle.emergency_deceleration_mps2` (what the train's brakes give)."""
    grade = (gradient_force_n(vehicle, line, grid) / vehicle.effective_mass_kg).tolist()
    top = max(float(fixed.max()), 1.0) * 1.01
    table_v = np.linspace(0.0, top, 2049)
    # Running minimum from standstill up: over a cell the speed runs from v_next up to the
    # reachable speed, and reading a_e at the upper end of this table never counts more
    # braking than the train has anywhere in between.
    table_d = np.minimum.accumulate(vehicle.emergency_deceleration_mps2(table_v)).tolist()
    inv_step = 1.0 / float(table_v[1])

    def deceleration(k: int, v: float) -> float:
        return table_d[min(int(v * inv_step) + 1, 2048)] + 0.5 * (grade[k] + grade[k + 1])

    return braking_curve(grid, fixed, deceleration)


def _ebi_curve(vehicle: Vehicle, line: Line, grid: np.ndarray, ebd: np.ndarray,
               step_s: float, iterations: int) -> np.ndarray:
    """EBI by bisection on the trigger speed at every grid point at once (Fig. 7, stages 1-2)."""
    brake = vehicle.emergency_brake
    m_eff = vehicle.effective_mass_kg
    t1, t2 = brake.traction_cutoff_s, brake.brake_build_up_s
    n_steps = max(1, int(math.ceil((t1 + t2) / step_s)))
    dt = (t1 + t2) / n_steps if t1 + t2 > 0 else 0.0
    cell, last = float(grid[1] - grid[0]), len(grid) - 1

    def stays_under(v0: np.ndarray) -> np.ndarray:
        s, v = grid.copy(), v0.copy()
        ok = v <= ebd + 1e-12
        for i in range(n_steps):
            grade = gradient_force_n(vehicle, line, s)
            traction = vehicle.traction.force_n(v) if (i + 0.5) * dt < t1 else 0.0
            a = (traction - grade) / m_eff
            s = s + v * dt + 0.5 * a * dt * dt
            v = np.maximum(v + a * dt, 0.0)
            # Uniform grid: index arithmetic instead of a search; the last limit holds past the stop.
            x = np.clip(s / cell, 0.0, last)
            k = np.minimum(x.astype(np.int64), last - 1)
            ebd_here = ebd[k] + (x - k) * (ebd[k + 1] - ebd[k])
            ok &= v <= ebd_here + 1e-12
        return ok

    return largest_passing_speed(stays_under, ebd, iterations)


def compute_safety_limits(vehicle: Vehicle, line: Line, grid_step_m: float = 1.0,
                          stage_step_s: float = 0.1, bisection_iterations: int = 22,
                          train_length_m: float | None = None) -> SafetyLimits:
    """EBI, warning and safety speed limits of `vehicle` on `line` (Sec. 4.1)."""
    require(math.isfinite(grid_step_m) and 0 < grid_step_m <= 10, "grid_step_m", grid_step_m,
            "a step in (0, 10] m", "compute_safety_limits")
    length = (vehicle.length_m or 0.0) if train_length_m is None else train_length_m
    require(math.isfinite(length) and length >= 0, "train_length_m", length, "a length >= 0",
            "compute_safety_limits")
    n = int(math.ceil(line.length_m / grid_step_m))
    grid = np.linspace(0.0, line.length_m, n + 1)
    fixed = _fixed_limit_on_grid(line, grid)
    ebd = _emergency_braking_curve(vehicle, line, grid, fixed)
    ebi = _ebi_curve(vehicle, line, grid, ebd, stage_step_s, bisection_iterations)
    permitted = permitted_limit(vehicle, line, grid, ebi, bisection_iterations)
    half_window = int(math.ceil(length / float(grid[1] - grid[0]) - 1e-9))
    buffered = minimum_filter1d(ebi, size=2 * half_window + 1, mode="nearest")
    warning = np.minimum(buffered, permitted)
    return SafetyLimits(fixed=SpeedCurve(grid, fixed), emergency_braking=SpeedCurve(grid, ebd),
                        ebi=SpeedCurve(grid, ebi), permitted=SpeedCurve(grid, permitted),
                        warning=SpeedCurve(grid, warning), train_length_m=length)


@lru_cache(maxsize=LIMITS_CACHE_SIZE)
def section_limits(vehicle: Vehicle, line: Line) -> SafetyLimits:
    """`compute_safety_limits` of a train on a line, kept for the LIMITS_CACHE_SIZE lines
    asked for last (keyed by value: the planners' problems of a section, its plants and its
    supervisors share them; `section_limits.cache_clear()` empties the cache)."""
    return compute_safety_limits(vehicle, line)
