"""Feasible reference profiles for tracking, built with the foundation's train model, and a
fast scalar look-up of a profile at the control step.

`coast_reference` drives the nominal train: traction at `traction_mu` (Eq. 3) up to a cruise
ceiling, cruise on it, coast from `coast_start_m`, brake at `brake_mu` (Eq. 5) onto the stop.
The ceiling is min(v_cruise, safety limit - margin), lowered ahead of each drop to a braking
curve at `brake_mu`, so cruising on it brakes in time for a lower limit. The trip time is
met by bisection on the coast start (coast mode, Sec. 4.2) and, when even the earliest coast
is too fast, on the cruise speed with no coasting (cruise mode). The acceleration is then
smoothed with a moving average of `smoothing_s` (jerk <= |da| / smoothing_s, a comfortable
shape, Eq. 16-17) and integrated again, so s, v and a stay consistent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from metro_ato.errors import InfeasibleError, require
from metro_ato.metrics import traction_energy_j
from metro_ato.model.dynamics import total_resistance_n
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.plant.tables import TrainTables
from metro_ato.profile import SpeedProfile
from metro_ato.safety.limits import SpeedCurve, compute_safety_limits
from metro_ato.sim.modes import Mode


@dataclass(frozen=True)
class CoastReferenceParams:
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
        k = int(x)
        if k >= len(self.brake_curve) - 1:
            return 0.0
        f = x - k
        return self.brake_curve[k] + f * (self.brake_curve[k + 1] - self.brake_curve[k])

    def drive(self, v_cruise: float, coast_start_m: float) -> tuple[list, list, list, list]:
        """(t, s, v, a) lists; a[j] acts on [t_j, t_j+1)."""
        p, tb, m = self.params, self.tables, self.m_eff
        dt = p.raw_step_s
        self.set_cruise_speed(v_cruise)
        t, s, v = 0.0, 0.0, 0.0
        ts, ss, vs, as_ = [], [], [], []
        mode = Mode.TRACTION
        for _ in range(int(3600.0 / dt)):
            r = tb.resistance_n(s, v)
            if mode != Mode.BRAKE and s > 1.0 and v >= self.brake_speed_at(s):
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
            if mode == Mode.BRAKE and v + a * dt <= 0.0:
                tau = -v / a if a < 0 else dt
                s += v * tau + 0.5 * a * tau * tau
                t += tau
                ts.append(t), ss.append(s), vs.append(0.0), as_.append(0.0)
                return ts, ss, vs, as_
            s += v * dt + 0.5 * a * dt * dt
            v = max(v + a * dt, 0.0)
            t += dt
        raise InfeasibleError(f"the reference run did not reach the stop (at {s:.1f} m)")


def _smooth(t: list, s: list, v: list, a: list, params: CoastReferenceParams,
            length_m: float) -> tuple[np.ndarray, ...]:
    """Resample a on the output step, moving-average it, integrate back to (t, s, v, a)."""
    dt = params.output_step_s
    t_raw = np.asarray(t)
    grid = np.arange(0.0, t_raw[-1], dt)
    k = np.clip(np.searchsorted(t_raw, grid, side="right") - 1, 0, len(a) - 1)
    acc = np.asarray(a)[k]
    width = max(1, int(round(params.smoothing_s / dt)))
    acc = np.convolve(np.concatenate([acc, np.zeros(width)]), np.ones(width) / width)[
        : len(acc) + width]
    # Integrate exactly for piecewise-constant acceleration, as the plant does.
    vel = np.concatenate([[0.0], np.cumsum(acc) * dt])
    acc = np.append(acc, 0.0)
    end = len(vel) - 1
    while end > 1 and vel[end - 1] <= 1e-9:
        end -= 1
    vel, acc = np.maximum(vel[: end + 1], 0.0), acc[: end + 1].copy()
    vel[-1], acc[-1] = 0.0, 0.0
    pos = np.concatenate([[0.0], np.cumsum(vel[:-1] * dt + 0.5 * acc[:-1] * dt * dt)])
    scale = length_m / pos[-1]  # removes the few centimetres of the discrete brake switch
    times = np.arange(len(vel)) * dt
    return times, pos * scale, vel * scale, acc * scale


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
    lo, hi = 0.0, line.length_m  # coast start: earlier = slower
    if run_time(driver.v_top, lo) >= goal:
        v_c, mode = driver.v_top, "coast"
        for _ in range(26):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if run_time(v_c, mid) >= goal else (lo, mid)
        coast = lo
    else:
        v_lo, v_hi, coast, mode = 0.5, driver.v_top, line.length_m, "cruise"
        if run_time(v_lo, coast) < goal:
            raise InfeasibleError(f"trip_time_s = {trip_time_s:g} s is too long for a reference")
        for _ in range(26):
            mid = 0.5 * (v_lo + v_hi)
            v_lo, v_hi = (mid, v_hi) if run_time(mid, coast) >= goal else (v_lo, mid)
        v_c = v_hi
    t, s, v, a = driver.drive(v_c, coast)
    times, pos, vel, acc = _smooth(t, s, v, a, params, line.length_m)
    modes = np.full(len(times), int(Mode.CRUISE), dtype=np.int8)
    modes[acc > 1e-4] = int(Mode.TRACTION)
    modes[times >= np.interp(coast, s, t)] = int(Mode.COAST)
    modes[acc < -0.2] = int(Mode.BRAKE)
    return SpeedProfile(times, pos, vel, acc, modes, {
        "method": f"{mode}-reference", "trip_time_s": trip_time_s, "cruise_speed_mps": v_c,
        "coast_start_m": coast, "traction_mu": params.traction_mu, "brake_mu": params.brake_mu,
        "smoothing_s": params.smoothing_s})


def profile_traction_n(profile: SpeedProfile, vehicle: Vehicle, line: Line) -> np.ndarray:
    """The traction force [N] the nominal train needs to follow `profile` (0 when braking)."""
    force = (vehicle.effective_mass_kg * profile.a_mps2
             + total_resistance_n(vehicle, line, profile.s_m, profile.v_mps))
    return np.maximum(force, 0.0)


def profile_energy_j(profile: SpeedProfile, vehicle: Vehicle, line: Line) -> float:
    """Traction energy of the reference itself (Eq. 11-13), the benchmark of Table 9."""
    return traction_energy_j(profile.s_m, profile_traction_n(profile, vehicle, line))
