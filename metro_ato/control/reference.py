"""Feasible reference profiles for tracking, built with the foundation's train model, and a
fast scalar look-up of a profile at the control step.

`coast_reference` drives the nominal train: traction at `traction_mu` (Eq. 3) up to a cruise
ceiling, cruise on it, coast from `coast_start_m`, brake at `brake_mu` (Eq. 5) onto the stop.
The ceiling is min(v_cruise, safety limit - margin), lowered ahead of each drop to a braking
curve at `brake_mu`, so cruising on it brakes in time for a lower limit. The trip time is
met by bisection on the coast start (coast mode, Sec. 4.2) and, when even the earliest coast
is too fast, on the cruise speed with no coasting (cruise mode). The acceleration is then
driving force is smoothed with a moving average of `smoothing_s` (jerk <= |dF| / (m
smoothing_s), a comfortable shape, Eq. 16-17) and the train is driven again with it, so s, v
and a stay consistent and feasible; gradient changes still step the acceleration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from metro_ato.errors import InfeasibleError, require
from metro_ato.metrics import traction_energy_j
from metro_ato.model.dynamics import cell_mean_line_resistance_n
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.model.tables import TrainTables
from metro_ato.profile import SpeedProfile
from metro_ato.safety.limits import SpeedCurve, compute_safety_limits
from metro_ato.sim.modes import Mode


@dataclass(frozen=True)
class CoastReferenceParams:
    """How a coasting reference is rebuilt for tracking: envelope shares, margin and smoothing."""
    traction_mu: float = 0.9       # leaves the controller headroom above the reference
    brake_mu: float = 0.85
    margin_mps: float = 0.3        # below the safety limit
    smoothing_s: float = 1.0       # moving average of the acceleration
    raw_step_s: float = 0.02
    output_step_s: float = 0.01

    def __post_init__(self) -> None:
        owner = "CoastReferenceParams"
        for name in ("traction_mu", "brake_mu"):
            value = getattr(self, name)
            require(math.isfinite(value) and 0.05 <= value <= 1.0, name, value,
                    "a control factor in [0.05, 1]", owner)
        require(math.isfinite(self.margin_mps) and self.margin_mps >= 0, "margin_mps",
                self.margin_mps, "a margin >= 0 m/s", owner)
        require(math.isfinite(self.smoothing_s) and 0 <= self.smoothing_s <= 10, "smoothing_s",
                self.smoothing_s, "a window in [0, 10] s", owner)
        for name in ("raw_step_s", "output_step_s"):
            value = getattr(self, name)
            require(math.isfinite(value) and 0 < value <= 0.1, name, value,
                    "a step in (0, 0.1] s", owner)


STOP_TOLERANCE_M = 0.01  # the reference stops this close to the station


class _Driver:
    """Fixed-step driving of the nominal train in plain floats (traction/cruise/coast/brake)."""

    def __init__(self, vehicle: Vehicle, line: Line, limit: SpeedCurve,
                 params: CoastReferenceParams) -> None:
        self.tables = TrainTables(vehicle, line)
        self.m_eff = vehicle.effective_mass_kg
        self.params = params
        self.length_m = line.length_m
        self.limit_mps = (np.minimum(limit.v_mps, vehicle.max_speed_mps)
                          - params.margin_mps).tolist()
        self.grid_step = float(limit.s_m[1] - limit.s_m[0])
        self.v_top = max(self.limit_mps)
        self.brake_curve = self._braking_curve()
        self.ceiling: list[float] = []

    def set_cruise_speed(self, v_cruise: float) -> None:
        """Ceiling min(v_cruise, limit - margin), lowered ahead of every drop so that braking
        at brake_mu meets it (backward pass in E = v^2/2)."""
        t, ds, mu = self.tables, self.grid_step, self.params.brake_mu
        cap = [min(v_cruise, x) for x in self.limit_mps]
        for k in range(len(cap) - 2, -1, -1):
            v = cap[k + 1]
            dec = (mu * t.max_braking_n(k * ds, v) + t.resistance_n(k * ds, v)) / self.m_eff
            reach = math.sqrt(v * v + 2.0 * max(dec, 0.0) * ds)
            if reach < cap[k]:
                cap[k] = reach
        self.ceiling = cap

    def ceiling_at(self, s: float) -> float:
        k = min(max(int(s / self.grid_step), 0), len(self.ceiling) - 1)
        return self.ceiling[k]

    def _braking_curve(self) -> list[float]:
        """v_b(s): the speed from which braking at brake_mu stops exactly at the line end."""
        n = int(math.ceil(self.length_m / self.grid_step))
        ds = self.length_m / n
        t = self.tables
        out = [0.0] * (n + 1)
        e = 0.0
        for k in range(n, 0, -1):
            v = math.sqrt(2.0 * e)
            s = k * ds
            dec = (self.params.brake_mu * t.max_braking_n(s, v) + t.resistance_n(s, v)) / self.m_eff
            e += dec * ds
            out[k - 1] = math.sqrt(2.0 * e)
        self.brake_ds = ds
        return out

    def brake_speed_at(self, s: float) -> float:
        x = s / self.brake_ds
        if x <= 0.0:
            return self.brake_curve[0]
        k = int(x)
        if k >= len(self.brake_curve) - 1:
            return 0.0
        f = x - k
        return self.brake_curve[k] + f * (self.brake_curve[k + 1] - self.brake_curve[k])

    def drive(self, v_cruise: float, coast_start_m: float,
              brake_offset_m: float = 0.0) -> tuple[list, list, list, list]:
        """(t, s, v, a) lists; a[j] acts on [t_j, t_j+1). The brake starts where the speed
        meets the braking curve shifted `brake_offset_m` towards the start."""
        p, tb, m = self.params, self.tables, self.m_eff
        dt = p.raw_step_s
        self.set_cruise_speed(v_cruise)
        t, s, v = 0.0, 0.0, 0.0
        ts, ss, vs, as_ = [], [], [], []
        mode, switch = Mode.TRACTION, None
        curve = self.brake_speed_at
        for _ in range(int(3600.0 / dt)):
            r = tb.resistance_n(s, v)
            if switch is not None:
                mode, switch = switch, None
            elif mode != Mode.BRAKE and s > 1.0 and v >= curve(s + brake_offset_m):
                mode = Mode.BRAKE
            elif mode in (Mode.TRACTION, Mode.CRUISE) and s >= coast_start_m:
                mode = Mode.COAST
            if mode == Mode.BRAKE:
                a = -(p.brake_mu * tb.max_braking_n(s, v, r) + r) / m
            elif mode == Mode.COAST:
                a = -r / m
            else:
                cap = self.ceiling_at(s + v * dt)
                a_trac = (p.traction_mu * tb.max_traction_n(s, v, r) - r) / m
                a_need = (cap - v) / dt
                if a_trac < a_need:
                    a = a_trac
                else:  # cruise: hold the ceiling with what it takes, inside the envelopes
                    f = m * a_need + r
                    f = min(f, tb.max_traction_n(s, v, r)) if f > 0 else -min(
                        -f, tb.max_braking_n(s, v, r))
                    a = (f - r) / m
            if v <= 0.0 and a < 0.0:
                if mode == Mode.COAST:
                    break  # stalled while coasting: this coast start is too early
                a = 0.0
            ts.append(t), ss.append(s), vs.append(v), as_.append(a)
            step = dt
            if mode != Mode.BRAKE:  # cut the step where the brake or the coast begins
                s1, v1 = s + (v + 0.5 * a * dt) * dt, v + a * dt
                g0, g1 = v - curve(s + brake_offset_m), v1 - curve(s1 + brake_offset_m)
                if s1 > 1.0 and g1 >= 0.0 > g0:
                    step, switch = dt * g0 / (g0 - g1), Mode.BRAKE
                elif mode != Mode.COAST and s < coast_start_m <= s1 and v > 0.0:
                    gap = coast_start_m - s
                    step = 2.0 * gap / (v + math.sqrt(max(v * v + 2.0 * a * gap, 0.0)))
                    switch = Mode.COAST
            if mode == Mode.BRAKE and v + a * dt <= 0.0:
                tau = -v / a if a < 0 else dt
                s += v * tau + 0.5 * a * tau * tau
                t += tau
                ts.append(t), ss.append(s), vs.append(0.0), as_.append(0.0)
                return ts, ss, vs, as_
            s += (v + 0.5 * a * step) * step
            v = max(v + a * step, 0.0)
            t += step
        raise InfeasibleError(f"the reference run did not reach the stop (at {s:.1f} m)")


def _smooth(driver: _Driver, t: list, s: list, v: list, a: list,
            params: CoastReferenceParams) -> tuple[np.ndarray, ...]:
    """Moving-average the driving force (not the acceleration: a gradient change is a step in
    acceleration the brake cannot smooth) and drive the train again with it."""
    dt = params.output_step_s
    tb, m = driver.tables, driver.m_eff
    t_raw = np.asarray(t)
    force = [m * ai + tb.resistance_n(si, vi) for si, vi, ai in zip(s, v, a)]
    # Cell averages of the piecewise-constant force on the output grid (impulse kept).
    impulse = np.concatenate([[0.0], np.cumsum(np.asarray(force[:-1]) * np.diff(t_raw))])
    grid = np.arange(0.0, t_raw[-1] + dt, dt)
    cell = np.diff(np.interp(grid, t_raw, impulse)) / dt
    width = max(1, int(round(params.smoothing_s / dt)))
    smooth = np.convolve(np.concatenate([cell, np.zeros(width)]), np.ones(width) / width)[
        : len(cell) + width].tolist()
    ts, ss, vs, as_ = [0.0], [0.0], [0.0], []
    tk = sk = vk = 0.0
    for k, f in enumerate(smooth):
        ak = (f - tb.resistance_n(sk, vk)) / m
        if vk <= 0.0 and ak < 0.0:
            ak = 0.0
        if vk + ak * dt < 0.0 or (k > len(smooth) // 2 and vk + ak * dt <= 0.0):
            step = -vk / ak if ak < 0.0 else dt
            as_.append(ak)
            sk += vk * step + 0.5 * ak * step * step
            tk += step
            ts.append(tk), ss.append(sk), vs.append(0.0)
            break
        as_.append(ak)
        sk += (vk + 0.5 * ak * dt) * dt
        vk += ak * dt
        tk += dt
        ts.append(tk), ss.append(sk), vs.append(vk)
    as_.append(0.0)
    return np.asarray(ts), np.asarray(ss), np.asarray(vs), np.asarray(as_)


def coast_reference(vehicle: Vehicle, line: Line, trip_time_s: float,
                    params: CoastReferenceParams = CoastReferenceParams(),
                    limit: SpeedCurve | None = None) -> SpeedProfile:
    """A feasible, smoothed coast-mode reference with running time `trip_time_s`."""
    require(math.isfinite(trip_time_s) and trip_time_s > 0, "trip_time_s", trip_time_s,
            "a finite time > 0 s", "coast_reference")
    if limit is None:
        limit = compute_safety_limits(vehicle, line).safety
    driver = _Driver(vehicle, line, limit, params)
    goal = trip_time_s - params.smoothing_s  # the moving average adds its width

    def run_time(v_c: float, s_c: float) -> float:
        try:
            return driver.drive(v_c, s_c)[0][-1]
        except InfeasibleError:
            return math.inf

    fastest = run_time(driver.v_top, line.length_m)
    if fastest > goal + 1e-6:
        raise InfeasibleError(
            f"trip_time_s = {trip_time_s:g} s is too short for a reference at "
            f"traction_mu {params.traction_mu:g}: the fastest takes "
            f"{fastest + params.smoothing_s:.2f} s")
    def solve(goal: float) -> tuple[float, float, str]:
        """(cruise speed, coast start, mode) of the raw run that takes `goal`."""
        lo, hi = 0.0, line.length_m  # coast start: earlier = slower
        if run_time(driver.v_top, lo) >= goal:
            for _ in range(26):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if run_time(driver.v_top, mid) >= goal else (lo, mid)
            return driver.v_top, lo, "coast"
        v_lo, v_hi = 0.5, driver.v_top
        if run_time(v_lo, line.length_m) < goal:
            raise InfeasibleError(f"trip_time_s = {trip_time_s:g} s is too long for a reference")
        for _ in range(26):
            mid = 0.5 * (v_lo + v_hi)
            v_lo, v_hi = (mid, v_hi) if run_time(mid, line.length_m) >= goal else (v_lo, mid)
        return v_hi, line.length_m, "cruise"

    def smoothed(v_c: float, coast: float) -> tuple:
        """The smoothed run, its brake start moved until it stops at the station."""
        best, offset, slope, last = None, 0.0, 1.4, None  # secant on the brake offset
        for _ in range(10):
            raw = driver.drive(v_c, coast, offset)
            out = _smooth(driver, *raw, params)
            miss = out[1][-1] - line.length_m
            if best is None or abs(miss) < abs(best[0]):
                best = (miss, raw, out)
            if abs(miss) <= STOP_TOLERANCE_M:
                break
            if last is not None and abs(miss - last[1]) > 1e-6:
                slope = min(max(-(miss - last[1]) / (offset - last[0]), 0.5), 3.0)
            last = (offset, miss)
            offset += miss / slope
        if abs(best[0]) > 10 * STOP_TOLERANCE_M:
            raise InfeasibleError(f"the smoothed reference misses the stop by {best[0]:.3f} m")
        return best[1], best[2]

    for _ in range(3):  # the smoothing changes the running time a little: correct the goal
        v_c, coast, mode = solve(goal)
        (t, s, _, _), (times, pos, vel, acc) = smoothed(v_c, coast)
        late = times[-1] - trip_time_s
        if abs(late) <= 0.02:
            break
        goal -= late
    modes = np.full(len(times), int(Mode.CRUISE), dtype=np.int8)
    modes[acc > 1e-4] = int(Mode.TRACTION)
    modes[times >= np.interp(coast, s, t)] = int(Mode.COAST)
    modes[acc < -0.2] = int(Mode.BRAKE)
    return SpeedProfile(times, pos, vel, acc, modes, {
        "method": f"{mode}-reference", "trip_time_s": trip_time_s, "cruise_speed_mps": v_c,
        "coast_start_m": coast, "traction_mu": params.traction_mu, "brake_mu": params.brake_mu,
        "smoothing_s": params.smoothing_s})


def profile_traction_n(profile: SpeedProfile, vehicle: Vehicle, line: Line) -> np.ndarray:
    """The traction force [N] the nominal train needs over each sample interval to follow
    `profile` (0 when braking), booked as the planners book a cell (planning/problem.py):
    m(1+gamma) a_j plus the resistance over [s_j, s_j+1], its speed terms as the trapezoid
    of the interval's two ends and the line's (gradient, curves, tunnels) as its mean over the
    interval (`cell_mean_line_resistance_n`); the last sample repeats the last interval."""
    s, v = profile.s_m, profile.v_mps
    if len(s) < 2:
        return np.zeros(len(s))
    static, quad = cell_mean_line_resistance_n(vehicle, line, np.maximum.accumulate(s))
    v2 = v * v
    davis = vehicle.davis.force_n(v)
    resistance = (0.5 * (davis[:-1] + davis[1:]) + static
                  + quad * 0.5 * (v2[:-1] + v2[1:]))
    force = vehicle.effective_mass_kg * profile.a_mps2[:-1] + resistance
    return np.maximum(np.append(force, force[-1]), 0.0)


def profile_energy_j(profile: SpeedProfile, vehicle: Vehicle, line: Line) -> float:
    """Traction energy of the reference itself (Eq. 11-13), the benchmark of Table 9, with
    the planners' accounting of a cell (`profile_traction_n`)."""
    return traction_energy_j(profile.s_m, profile_traction_n(profile, vehicle, line))
