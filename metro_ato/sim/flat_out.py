"""The fastest possible run under a speed limit, computed over distance in E = v^2 / 2.

Backward pass: the highest speed from which full braking still meets every limit ahead and
stops at the end; forward pass: full traction from standstill, capped by the limit and by the
backward curve. dE/ds = a(s, v) is integrated with Heun's method on a uniform grid; running
time sums 2 ds / (v_k + v_{k+1}) (exact for constant acceleration in a cell). Speed-dependent
terms are tabulated once so the passes run in plain Python floats.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from metro_ato.errors import InfeasibleError, require
from metro_ato.model.dynamics import line_resistance_n
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.safety.limits import SpeedCurve
from metro_ato.sim.modes import Mode, Run

SPEED_TABLE_STEP_MPS = 0.01


@dataclass(frozen=True)
class SpeedCeiling:
    """The fastest profile v(s) and its running time."""

    s_m: np.ndarray
    v_mps: np.ndarray
    running_time_s: float


class _Tables:
    """a_traction(k, v) and a_braking(k, v) [m/s^2] at grid point k, from tabulated terms."""

    def __init__(self, vehicle: Vehicle, line: Line, grid: np.ndarray) -> None:
        m_eff = vehicle.effective_mass_kg
        speeds = np.arange(0.0, vehicle.max_speed_mps + 2 * SPEED_TABLE_STEP_MPS,
                           SPEED_TABLE_STEP_MPS)
        davis = vehicle.davis.force_n(speeds)
        self.trac = ((vehicle.traction.force_n(speeds) - davis) / m_eff).tolist()
        self.brake = ((vehicle.braking.force_n(speeds) + davis) / m_eff).tolist()
        self.davis = (davis / m_eff).tolist()
        static = line_resistance_n(vehicle, line, grid, np.zeros_like(grid))
        quad = line_resistance_n(vehicle, line, grid, np.ones_like(grid)) - static
        self.static = (static / m_eff).tolist()
        self.quad = (quad / m_eff).tolist()
        self.a_max = vehicle.max_acceleration_mps2
        self.d_max = vehicle.max_deceleration_mps2
        self.last = len(speeds) - 2

    def _lookup(self, table: list[float], v: float) -> float:
        x = v / SPEED_TABLE_STEP_MPS
        i = min(int(x), self.last)
        f = min(x - i, 1.0)
        return table[i] + f * (table[i + 1] - table[i])

    def traction(self, k: int, v: float) -> float:
        a = self._lookup(self.trac, v) - self.static[k] - self.quad[k] * v * v
        return a if self.a_max is None else min(a, self.a_max)

    def braking(self, k: int, v: float) -> float:
        resist = self._lookup(self.davis, v) + self.static[k] + self.quad[k] * v * v
        d = self._lookup(self.brake, v) + self.static[k] + self.quad[k] * v * v
        return d if self.d_max is None else max(min(d, self.d_max), resist)


def _integrate(cap: list[float], ds: float, accel: Callable[[int, float], float],
               order: range, start_e: float) -> list[float]:
    """E along `order` with dE/ds = accel (Heun), capped by cap^2/2; returns speeds."""
    speeds = [0.0] * len(cap)
    e = min(start_e, 0.5 * cap[order[0]] ** 2)
    step = order.step
    for k in order:
        speeds[k] = math.sqrt(max(2.0 * e, 0.0))
        nxt = k + step
        if not 0 <= nxt < len(cap):
            break
        v = speeds[k]
        e_pred = e + ds * accel(k, v)
        v_pred = math.sqrt(max(2.0 * e_pred, 0.0))
        e = e + 0.5 * ds * (accel(k, v) + accel(nxt, v_pred))
        e = min(e, 0.5 * cap[nxt] ** 2)
    return speeds


def speed_ceiling(vehicle: Vehicle, line: Line, limit: SpeedCurve | None = None,
                  step_m: float | None = None) -> SpeedCeiling:
    """Fastest profile from standstill at 0 to standstill at `line.length_m` under `limit`
    (default: the fixed line limits)."""
    if step_m is None:
        step_m = max(0.5, line.length_m / 40000.0)
    require(math.isfinite(step_m) and step_m > 0, "step_m", step_m, "a step > 0 m",
            "speed_ceiling")
    n = max(2, int(math.ceil(line.length_m / step_m)))
    grid = np.linspace(0.0, line.length_m, n + 1)
    ds = float(grid[1] - grid[0])
    if limit is None:
        upper = np.append(grid[1:], grid[-1])
        cap_arr = np.minimum(line.speed_limits_mps.minimum_over(grid, upper),
                             line.speed_limit_mps_at(grid))
    else:
        cap_arr = limit.at(grid)
    cap_arr = np.minimum(cap_arr, vehicle.max_speed_mps)
    tables = _Tables(vehicle, line, grid)
    backward = _integrate(cap_arr.tolist(), ds, tables.braking, range(n, -1, -1), 0.0)
    forward = _integrate(backward, ds, tables.traction, range(0, n + 1), 0.0)
    v = np.asarray(forward)
    v[-1] = 0.0
    inner = v[1:-1]
    if np.any(inner <= 1e-6):
        where = float(grid[1:-1][np.argmax(inner <= 1e-6)])
        raise InfeasibleError(
            f"{vehicle.name} cannot run {line.name}: it stalls at {where:.1f} m "
            "(the traction envelope cannot overcome the resistance there)")
    dt = 2.0 * ds / (v[:-1] + v[1:])
    return SpeedCeiling(s_m=grid, v_mps=v, running_time_s=float(np.sum(dt)))


def minimum_running_time_s(vehicle: Vehicle, line: Line, limit: SpeedCurve | None = None,
                           step_m: float | None = None) -> float:
    """Running time of the fastest run under `limit` (default: the fixed line limits)."""
    return speed_ceiling(vehicle, line, limit, step_m).running_time_s


def flat_out_run(vehicle: Vehicle, line: Line, limit: SpeedCurve | None = None,
                 step_m: float | None = None) -> Run:
    """The fastest run as a `Run` sampled at the distance grid, with the forces it needs."""
    ceiling = speed_ceiling(vehicle, line, limit, step_m)
    s, v = ceiling.s_m, ceiling.v_mps
    dt = 2.0 * np.diff(s) / (v[:-1] + v[1:])
    t = np.concatenate([[0.0], np.cumsum(dt)])
    a = np.append(np.diff(v) / dt, 0.0)
    need = vehicle.effective_mass_kg * a + line_resistance_n(vehicle, line, s, v) \
        + vehicle.davis.force_n(v)
    traction = np.maximum(need, 0.0)
    braking = np.where(need < 0.0, -need, 0.0)
    traction[-1] = braking[-1] = 0.0
    mode = np.where(braking > 0, Mode.BRAKE, np.where(a > 1e-9, Mode.TRACTION, Mode.CRUISE))
    mode = np.where((traction == 0) & (braking == 0) & (np.abs(a) > 1e-9), Mode.COAST, mode)
    return Run(t_s=t, s_m=s, v_mps=v, a_mps2=a, traction_n=traction, braking_n=braking,
               mode=mode.astype(np.int8), stopped=True, message="flat-out")
