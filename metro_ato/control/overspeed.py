"""The ATO's overspeed guard: no command takes the train over the safety limit (not in the
paper; docs/CONTROL.md, "Overspeed guard").

A controller that overshoots its reference (ATSMC without the observer at a long delay, a
recovery, a badly tuned candidate) would otherwise leave the speed to the plant's ATP, which
brakes to standstill. The supervisor therefore caps every command, on the nominal actuator of
Eq. 28 (T_d, tau), by a control barrier on the fallback of braking fully:

- the commands issued are replayed through the nominal lag: z, the actuator's a_c at
  t + T_d (wound up by a command beyond the drive's range, as the plant's is), and the last
  n = T_d / dt values of z as the drive delivers them, which are the a_c of the next n plant
  steps (whole steps; a fractional delay is rounded down). They take the train to
  v_d = v + sum(z) dt - r T_d at s_d when the command issued now acts (r: the nominal
  resistance per unit effective mass averaged over that path);
- from there the fallback brakes as hard as the drive can (u_b), against the steepest pull r
  of its path: z(th) = u_b + (z - u_b) e^(-th / tau), v(th) = v_d + (u_b - r) th +
  (z - u_b) tau (1 - e^(-th / tau)) and the position by its integral;
- the supervised speed g = v + tau F_t / m adds what a traction still gives after the ATP
  cuts it (as the ATP supervises a driving train). Its slack h = G - g is read at th = 0
  and at SETTLE_POINTS points up to SETTLE_LAGS tau, G the smallest guard curve over the
  distance covered since the previous point: the highest speed from which braking fully
  keeps the train GUARD_MARGIN_MPS under the safety limit W everywhere ahead (`GuardCurve`),
  so a fallback that has settled on the brake under G stays under W;
- the command issued now instead of u_b raises every later g by at most (u - u_b) dt, so
  the next step's slack is h' = min over th >= dt of the slack, less (u - u_b) dt. The guard
  asks h' >= (1 - dt / T_g) h (T_g = GUARD_TIME_CONSTANT_S): the slack shrinks no faster than
  with time constant T_g, and a train inside it stays inside. Where the fallback starts
  braking at once this is u <= r + h / T_g.

The cap binds only within about (u - r) T_g of the guard curve: a controller that keeps to a
plan of the graph (0.2 m/s under the safety limit, the ATP's room for the traction included)
is left alone.
"""
from __future__ import annotations

import math
from functools import lru_cache

from mypy_extensions import mypyc_attr
import numpy as np

from metro_ato.control.base import CommandRange, check_actuator
from metro_ato.control.smc import LineResistance
from metro_ato.errors import require
from metro_ato.model.line import Line
from metro_ato.model.tables import TrainTables
from metro_ato.model.vehicle import Vehicle
from metro_ato.plant.actuator import lag_factor
from metro_ato.plant.atp import WindowMin
from metro_ato.safety.limits import SafetyLimits, SpeedCurve, braking_curve, section_limits
from metro_ato.safety.supervision import pair_min

GUARD_TIME_CONSTANT_S = 0.1  # the slack to the limit shrinks no faster than this
GUARD_MARGIN_MPS = 0.05      # the supervised speed stays this far under the limit
RESUM_STEPS = 4096           # the running sum of the window is recomputed this often
SETTLE_LAGS = 3.0            # the fallback is followed for this many tau
SETTLE_POINTS = 6            # points of the fallback at which the slack is read
MAX_LAG_S = 10.0             # the longest nominal lag (the nodes' range) the tables cover
GUARD_REACH_S = SETTLE_LAGS * MAX_LAG_S  # the longest fallback they cover
CURVE_CACHE_SIZE = 16        # (train, line) pairs whose guard curve is kept


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class GuardCurve:
    """What the guard reads of one nominal train on one line: G(s), the highest speed from
    which braking as hard as the drive can (the line's resistance helping, Eq. 4-8) keeps
    the train GUARD_MARGIN_MPS under the safety limit W everywhere ahead, and the line's
    static resistance per unit effective mass (gradients, curves, R_b(0)), as sparse tables
    of window minima and a running integral on the limit's grid; the line resistance and
    the command range (`tables`). Windows up to `reach_s` of the fastest speed."""

    __slots__ = ("tables", "known", "command_range", "curve", "static", "static_sum",
                 "step_m", "inv_step", "last", "top_mps", "reach_s")

    def __init__(self, tables: TrainTables, limit: SpeedCurve, reach_s: float) -> None:
        self.tables, self.reach_s = tables, reach_s
        self.known = LineResistance(tables)
        self.command_range = CommandRange(tables)
        grid = np.asarray(limit.s_m, dtype=float)
        self.step_m = float(grid[1] - grid[0])
        self.inv_step = 1.0 / self.step_m
        self.last = len(grid) - 1
        # The limit between grid points reads the smaller neighbour (as SpeedCurve.at does).
        curve = self._braking_curve(grid, pair_min(np.asarray(limit.v_mps, dtype=float))
                                    - GUARD_MARGIN_MPS)
        self.top_mps = float(curve.max())
        max_cells = int(math.ceil((self.top_mps * reach_s + 2.0) * self.inv_step)) + 1
        self.curve = WindowMin(curve, max_cells)
        static = np.asarray([-self.known.at(float(x), 0.0) for x in grid])
        self.static = WindowMin(pair_min(static), max_cells)
        self.static_sum = np.concatenate(([0.0], np.cumsum(
            0.5 * (static[1:] + static[:-1]) * np.diff(grid)))).tolist()

    def _braking_curve(self, grid: np.ndarray, ceiling: np.ndarray) -> np.ndarray:
        """min(ceiling, the full-braking curve of every point ahead) (`braking_curve`): the
        drive's braking at the cell's start, with the line's resistance there."""
        known, tables = self.known, self.tables
        inv_m = 1.0 / tables.effective_mass_kg
        starts = grid.tolist()

        def deceleration(k: int, v: float) -> float:
            s = starts[k]
            return tables.max_braking_n(s, v) * inv_m - known.at(s, v)

        return braking_curve(grid, ceiling, deceleration)

    def minimum(self, first_m: float, last_m: float) -> float:
        """The smallest G between two positions."""
        first, last = self._cells(first_m, last_m)
        return self.curve.minimum(first, last)

    def least_static(self, first_m: float, last_m: float) -> float:
        """The smallest static resistance between two positions (the steepest pull)."""
        first, last = self._cells(first_m, last_m)
        return self.static.minimum(first, last)

    def mean_static(self, first_m: float, last_m: float) -> float:
        """The static resistance averaged over the path between two positions."""
        if last_m - first_m < self.step_m:
            return self.least_static(first_m, last_m)
        return (self._integral(last_m) - self._integral(first_m)) / (last_m - first_m)

    def _cells(self, first_m: float, last_m: float) -> tuple[int, int]:
        """The grid cells from the one holding `first_m` to the one past `last_m`."""
        inv = self.inv_step
        return (int(first_m * inv) if first_m > 0.0 else 0,
                int(last_m * inv) + 1 if last_m > 0.0 else 0)

    def _integral(self, s_m: float) -> float:
        x = s_m * self.inv_step
        k = int(x) if x > 0.0 else 0
        if k >= self.last:
            k = self.last - 1
        frac = x - k
        table = self.static_sum
        return table[k] + frac * (table[k + 1] - table[k])


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class OverspeedGuard:
    """The cap on the command of one train on one line (module docstring): `curve` its
    `GuardCurve`, T_d = `delay_s`, tau = `lag_s`, control step `dt_s`."""

    __slots__ = ("delay_s", "lag_s", "dt_s", "time_constant_s", "_alpha", "_n", "_ring",
                 "_head", "_sum", "_z", "_steps", "_known", "_range", "_curve", "_settle",
                 "_fallback_s")

    def __init__(self, curve: GuardCurve, delay_s: float, lag_s: float, dt_s: float) -> None:
        check_actuator("OverspeedGuard", delay_s, lag_s, dt_s)
        longest = curve.reach_s / SETTLE_LAGS
        require(lag_s <= longest, "lag_s", lag_s, f"a lag up to {longest:g} s (the guard "
                "curve's windows)", "OverspeedGuard")
        self.delay_s, self.lag_s, self.dt_s = delay_s, lag_s, dt_s
        self.time_constant_s = max(GUARD_TIME_CONSTANT_S, 2.0 * dt_s)
        self._alpha = lag_factor(lag_s, dt_s)
        self._n = int(math.floor(delay_s / dt_s + 1e-9))
        self._curve = curve
        self._known = curve.known
        self._range = curve.command_range
        self._fallback_s = SETTLE_LAGS * lag_s
        self._settle = [(theta, math.exp(-theta / lag_s)) for theta in (
            SETTLE_LAGS * lag_s * (j + 1) / SETTLE_POINTS for j in range(SETTLE_POINTS))]
        self._ring = [0.0] * max(self._n, 1)
        self.reset()

    def reset(self) -> None:
        """An empty actuator (the train at rest, nothing issued)."""
        self._ring = [0.0] * max(self._n, 1)
        self._head = 0
        self._sum = 0.0
        self._z = 0.0
        self._steps = 0

    def cap(self, s_m: float, v_mps: float, u_mps2: float) -> float:
        """The command `u_mps2` capped for the measured state (s, v) (module docstring)."""
        delay, lag, dt = self.delay_s, self.lag_s, self.dt_s
        known, curve = self._known, self._curve
        v = v_mps if v_mps > 0.0 else 0.0
        # The resistance over the path to s_d averaged, and the steepest pull of the
        # fallback's path; the speed's part (R_b(v) - R_b(0)) where each begins.
        s_d = s_m + v * delay
        r_path = curve.mean_static(s_m, s_d) - known.speed_part(s_m, v)
        v_d = v + self._sum * dt - r_path * delay if self._n > 0 else v
        if v_d < 0.0:
            v_d = 0.0
        s_d = s_m + 0.5 * (v + v_d) * delay
        r = curve.least_static(s_d, s_d + v_d * self._fallback_s) - known.speed_part(s_d, v_d)
        z = self._z
        top, u_b = self._range.at(s_d, v_d, math.inf, -math.inf)
        gain = lag * _traction(z, top)
        # g' at th = 0: the speed's while a wound-up or braking actuator keeps the force
        slope = top - r if z >= top else u_b - r if z > 0.0 else z - r
        # Far from the curve: the whole fallback under one bound (its speed at most v_d plus
        # the largest acceleration it can have) leaves the cap above u.
        rise = _traction(z, top) - r
        v_up = v_d + rise * self._fallback_s if rise > 0.0 else v_d
        h_low = curve.minimum(s_d, s_d + v_up * self._fallback_s) - v_up - gain
        if u_b - (slope if slope > 0.0 else 0.0) + h_low / self.time_constant_s >= u_mps2:
            return u_mps2
        # The slack at th = 0, and the same point one step on (its slope under the fallback).
        h = curve.minimum(s_d, s_d) - v_d - gain
        h_next = h - slope * dt
        dz = z - u_b
        s_prev = s_d
        for theta, decay in self._settle:
            v_th = v_d + (u_b - r) * theta + dz * lag * (1.0 - decay)
            if v_th <= 0.0:
                break
            s_th = (s_d + v_d * theta + 0.5 * (u_b - r) * theta * theta
                    + dz * lag * (theta - lag * (1.0 - decay)))
            z_th = u_b + dz * decay
            slack = curve.minimum(s_prev, s_th) - v_th - lag * _traction(z_th, top)
            if slack < h:
                h = slack
            if slack < h_next:
                h_next = slack
            s_prev = s_th
        u_cap = u_b + (h_next - (1.0 - dt / self.time_constant_s) * h) / dt
        if u_mps2 <= u_cap:
            return u_mps2
        return u_cap if u_cap > u_b else u_b

    def issue(self, s_m: float, v_mps: float, u_mps2: float) -> None:
        """Replay the command issued at the measured state (s, v) through the nominal lag:
        z as the actuator's a_c (a command beyond the drive's range winds it up, as it does
        the plant's), the window as the drive delivers it at (s, v)."""
        z = self._z + self._alpha * (u_mps2 - self._z)
        self._z = z
        if self._n == 0:
            return
        z, _ = self._range.clip(z, s_m, v_mps if v_mps > 0.0 else 0.0, math.inf, -math.inf)
        ring, head = self._ring, self._head
        self._sum += z - ring[head]
        ring[head] = z
        self._head = head + 1 if head + 1 < self._n else 0
        self._steps += 1
        if self._steps % RESUM_STEPS == 0:
            self._sum = math.fsum(ring)


def _traction(z: float, top: float) -> float:
    """The traction part of the actuator's a_c, as far as the drive delivers it."""
    return 0.0 if z <= 0.0 else top if z > top else z


@lru_cache(maxsize=CURVE_CACHE_SIZE)
def guard_curve(vehicle: Vehicle, line: Line) -> GuardCurve:
    """The `GuardCurve` of `vehicle` (its nominal tables) on `line` under its safety limit,
    kept for the CURVE_CACHE_SIZE lines asked for last (every run of a section shares it).
    Its windows cover nominal lags up to MAX_LAG_S."""
    return GuardCurve(TrainTables(vehicle, line), section_limits(vehicle, line).safety,
                      GUARD_REACH_S)


def guard_for(vehicle: Vehicle, line: Line, delay_s: float, lag_s: float, dt_s: float,
              limits: SafetyLimits | None = None,
              tables: TrainTables | None = None) -> OverspeedGuard:
    """The guard of `vehicle` on `line` for the nominal actuator (T_d, tau) at step dt,
    under `limits` (None: the section's): the cached `guard_curve` when they are the
    section's (by value), else a curve of their own on `tables` (default: the train's)."""
    if limits is None or _same_curve(limits.safety, section_limits(vehicle, line).safety):
        curve = guard_curve(vehicle, line)
    else:
        curve = GuardCurve(tables if tables is not None else TrainTables(vehicle, line),
                           limits.safety, GUARD_REACH_S)
    return OverspeedGuard(curve, delay_s, lag_s, dt_s)


def _same_curve(a: SpeedCurve, b: SpeedCurve) -> bool:
    return a is b or (np.array_equal(a.s_m, b.s_m) and np.array_equal(a.v_mps, b.v_mps))
