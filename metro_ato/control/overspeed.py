"""The ATO's overspeed guard: no command takes the train over the safety limit (not in the
paper; docs/CONTROL.md, "Overspeed guard").

A controller that overshoots its reference (ATSMC without the observer at a long delay, a
recovery, a badly tuned candidate) would otherwise leave the speed to the plant's ATP, which
brakes to standstill. The supervisor therefore caps every command, on the nominal actuator of
Eq. 28 (T_d, tau), by a control barrier on the fallback of braking fully:

- the commands issued are replayed through the nominal lag: z, the actuator's a_c at
  t + T_d, and the last n = T_d / dt values of z, which are the a_c of the next n plant
  steps (whole steps; a fractional delay is rounded down). They take the train to
  v_d = v + sum(z) dt - r T_d at s_d when the command issued now acts (r: the nominal
  resistance per unit effective mass, read half-way along that path);
- from there the fallback brakes as hard as the drive can (u_b): with r held at its value
  at (s_d, v_d), z(th) = u_b + (z - u_b) e^(-th / tau), v(th) = v_d + (u_b - r) th +
  (z - u_b) tau (1 - e^(-th / tau)) and the position by its integral;
- the supervised speed g = v + tau max(z, 0) adds what a traction still gives after the ATP
  cuts it (as the ATP supervises a driving train); the slack h(th) = W - GUARD_MARGIN_MPS - g,
  W the smallest safety limit over the distance covered since the previous point of th, is
  read at th = 0 and at SETTLE_POINTS points up to SETTLE_LAGS tau;
- the command issued now instead of u_b raises every later g by at most (u - u_b) dt, so
  h' = min over th >= dt of the slack less (u - u_b) dt is the next step's slack. The guard
  asks h' >= (1 - dt / T_g) h (T_g = GUARD_TIME_CONSTANT_S): the slack may shrink no faster
  than with time constant T_g, and a train inside it stays inside. Where the fallback starts
  braking at once this is u <= r + h / T_g.

The cap binds only within about (u - r) T_g of the limit: a controller that keeps to a plan
of the graph (0.2 m/s under the safety limit, the ATP's room for the traction included) is
left alone. Beyond SETTLE_LAGS tau the train is taken to follow the limit by braking, which
holds where the EBI is built on the braking the drive has (`Vehicle.emergency_deceleration`).
The commands replayed are what the drive can deliver at the measured state (`CommandRange`).
"""
from __future__ import annotations

import math

from mypy_extensions import mypyc_attr

from metro_ato.control.base import CommandRange
from metro_ato.control.smc import LineResistance
from metro_ato.model.line import Line
from metro_ato.model.tables import TrainTables
from metro_ato.model.vehicle import Vehicle
from metro_ato.plant.actuator import lag_factor
from metro_ato.safety.limits import SpeedCurve, section_limits
from metro_ato.safety.supervision import SparseMin, pair_min

GUARD_TIME_CONSTANT_S = 0.1  # the slack to the limit shrinks no faster than this
GUARD_MARGIN_MPS = 0.05      # the supervised speed stays this far under the limit
RESUM_STEPS = 4096           # the running sum of the window is recomputed this often
SETTLE_LAGS = 3.0            # the fallback is followed for this many tau
SETTLE_POINTS = 6            # points of the fallback at which the slack is read


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class OverspeedGuard:
    """The cap on the command of one train on one line (module docstring): `limit` the
    safety limit W(s) on the line's coordinates, `tables` the nominal train's, T_d =
    `delay_s`, tau = `lag_s`, control step `dt_s`."""

    __slots__ = ("delay_s", "lag_s", "dt_s", "time_constant_s", "_alpha", "_n", "_ring",
                 "_head", "_sum", "_z", "_steps", "_known", "_range", "_levels", "_log2",
                 "_inv_step", "_last", "_max_cells", "_settle")

    def __init__(self, tables: TrainTables, limit: SpeedCurve, delay_s: float, lag_s: float,
                 dt_s: float) -> None:
        self.delay_s, self.lag_s, self.dt_s = delay_s, lag_s, dt_s
        self.time_constant_s = max(GUARD_TIME_CONSTANT_S, 2.0 * dt_s)
        self._alpha = lag_factor(lag_s, dt_s)
        self._n = int(math.floor(delay_s / dt_s + 1e-9))
        self._known = LineResistance(tables)
        self._range = CommandRange(tables)
        grid = limit.s_m
        self._inv_step = 1.0 / float(grid[1] - grid[0])
        self._last = len(grid) - 1
        top = float(limit.v_mps.max())
        reach_s = delay_s + self.time_constant_s + SETTLE_LAGS * lag_s
        self._max_cells = int(math.ceil((top * reach_s + 2.0) * self._inv_step)) + 1
        # The limit between grid points reads the smaller neighbour (as SpeedCurve.at does).
        table = SparseMin(pair_min(limit.v_mps), self._max_cells + 1)
        self._levels = [level.tolist() for level in table.levels]
        self._log2 = [0, 0] + [int(math.floor(math.log2(w)))
                               for w in range(2, self._max_cells + 2)]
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
        known = self._known
        v = v_mps if v_mps > 0.0 else 0.0
        r_path = -known.at(s_m + 0.5 * v * delay, v)
        v_d = v + self._sum * dt - r_path * delay if self._n > 0 else v
        if v_d < 0.0:
            v_d = 0.0
        s_d = s_m + 0.5 * (v + v_d) * delay
        r = -known.at(s_d, v_d)
        z = self._z
        _, u_b = self._range.at(s_d, v_d, math.inf, -math.inf)
        # The slack at th = 0, and the same point one step on (its slope under the fallback).
        h = self._limit_over(s_d, s_d) - GUARD_MARGIN_MPS - v_d - (lag * z if z > 0.0 else 0.0)
        slope = u_b - r if z > 0.0 else z - r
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
            slack = (self._limit_over(s_prev, s_th) - GUARD_MARGIN_MPS - v_th
                     - (lag * z_th if z_th > 0.0 else 0.0))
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
        """Replay the command issued at the measured state (s, v) through the nominal lag."""
        u, _ = self._range.clip(u_mps2, s_m, v_mps if v_mps > 0.0 else 0.0, math.inf,
                                -math.inf)
        z = self._z + self._alpha * (u - self._z)
        self._z = z
        if self._n == 0:
            return
        ring, head = self._ring, self._head
        self._sum += z - ring[head]
        ring[head] = z
        self._head = head + 1 if head + 1 < self._n else 0
        self._steps += 1
        if self._steps % RESUM_STEPS == 0:
            self._sum = math.fsum(ring)

    def _limit_over(self, first_m: float, last_m: float) -> float:
        """The smallest limit between two positions (clipped to the line and to the
        longest reach)."""
        inv = self._inv_step
        first = int(first_m * inv) if first_m > 0.0 else 0
        last = int(last_m * inv) + 1 if last_m > 0.0 else 0
        if first > self._last:
            first = self._last
        if last > first + self._max_cells:
            last = first + self._max_cells
        if last > self._last:
            last = self._last
        if last < first:
            last = first
        j = self._log2[last - first + 1]
        table = self._levels[j]
        a, b = table[first], table[last - (1 << j) + 1]
        return a if a < b else b


def guard_for(tables: TrainTables, vehicle: Vehicle, line: Line, delay_s: float,
              lag_s: float, dt_s: float) -> OverspeedGuard:
    """The guard of `vehicle` (nominal `tables`) on `line` under its safety limit."""
    return OverspeedGuard(tables, section_limits(vehicle, line).safety, delay_s, lag_s, dt_s)
