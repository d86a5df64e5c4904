"""What every tracking controller shares: the protocol, the command it returns, its output
bounds, and a scalar look-up of the reference at the control step.

Controllers are pure: no clocks, no logging. `step(t_s, s_m, v_mps, reference)` gets the
measured position and speed and returns a `Command`; a NaN or infinite input returns the safe
command (full service brake) with status `STATUS_INVALID_INPUT`.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Protocol

from mypy_extensions import mypyc_attr
import numpy as np

from metro_ato.errors import ParameterError, require
from metro_ato.model.tables import TrainTables, speed_table_value
from metro_ato.profile import SpeedProfile
from metro_ato.sim.modes import Mode

STATUS_OK = "ok"
STATUS_SATURATED = "saturated"
STATUS_INVALID_INPUT = "invalid-input"
STATUS_HOLD = "hold"  # stopped at the platform: holding brake
POSITION_STEP_M = 0.5  # grid of ReferenceTable.speed_at_position
COAST_MODE = int(Mode.COAST)


def at_platform(t_s: float, s_m: float, v_mps: float, reference: "ReferenceTable",
                window_m: float, standstill_mps: float) -> bool:
    """The stopping logic shared by all controllers: once the reference has ended, a train
    (almost) at rest within `window_m` of the stop is held by the brake instead of creeping
    towards the last centimetres; a train stopped further away keeps tracking."""
    return (t_s >= reference.end_time_s and v_mps <= standstill_mps
            and abs(s_m - reference.stop_m) <= window_m)


class Command(NamedTuple):
    """One controller output: the commanded acceleration a_t (Eq. 28) and what produced it."""
    a_cmd_mps2: float   # commanded acceleration a_t (Eq. 28), force per nominal effective mass
    status: str


def make_command(a_cmd_mps2: float, status: str) -> Command:
    """Command(a, status) without the Python-level NamedTuple constructor (3x cheaper)."""
    return _new_tuple(Command, (a_cmd_mps2, status))


_new_tuple = tuple.__new__


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class ReferenceTable:
    """A reference resampled on a uniform time grid, read in O(1) with plain floats.

    `at(t)` gives (s, v, a): s and v interpolated, a held over the step (as the profile
    stores it); before the start the first sample, after the end the stop at standstill.
    `cells_s_m` are the positions between which the profile's accelerations hold (its own
    samples; empty for a table built from arrays): a planner books each cell with the line's
    mean resistance over it, and a controller that feeds the known resistance forward reads
    it the same way (`smc.LineResistance`). The table does not check its values: a
    controller checks what it reads.
    """

    __slots__ = ("dt_s", "_inv", "_s", "_v", "_a", "_n", "end_time_s", "stop_m", "_s0",
                 "_pos_inv", "_v_pos", "_pos_last", "_coast", "cells_s_m")

    def __init__(self, s_m: list[float], v_mps: list[float], a_mps2: list[float],
                 dt_s: float, coast: list[bool] | None = None,
                 cells_s_m: list[float] | None = None) -> None:
        require(math.isfinite(dt_s) and dt_s > 0, "dt_s", dt_s, "a step > 0 s",
                "ReferenceTable")
        n = len(s_m)
        if n < 2 or len(v_mps) != n or len(a_mps2) != n:
            raise ParameterError("s_m/v_mps/a_mps2", (n, len(v_mps), len(a_mps2)),
                                 "equal lengths of at least 2", "ReferenceTable")
        self.dt_s, self._inv = dt_s, 1.0 / dt_s
        self._s, self._v, self._a = list(s_m), list(v_mps), list(a_mps2)
        self._n = n
        if coast is not None and len(coast) != n:
            raise ParameterError("coast", len(coast), f"one flag per sample ({n})",
                                 "ReferenceTable")
        self._coast = [bool(c) for c in coast] if coast is not None else [False] * n
        self.cells_s_m: list[float] = [] if cells_s_m is None else list(cells_s_m)
        self.end_time_s = (n - 1) * dt_s
        self.stop_m = self._s[-1]
        # The reference speed over position (POSITION_STEP_M grid) for speed_at_position.
        s_arr, v_arr = np.asarray(self._s), np.asarray(self._v)
        self._s0 = float(s_arr[0])
        if (np.all(np.isfinite(s_arr)) and np.all(np.isfinite(v_arr))
                and s_arr[-1] > s_arr[0] and np.all(np.diff(s_arr) >= 0.0)):
            grid = np.arange(self._s0, self.stop_m + POSITION_STEP_M, POSITION_STEP_M)
            unique, first = np.unique(s_arr, return_index=True)
            self._v_pos = np.interp(grid, unique, v_arr[first]).tolist()
        else:  # not a finite forward run: no position look-up (reads the last speed)
            self._v_pos = [float(v_arr[-1])] * 2
        self._v_pos.append(self._v_pos[-1])
        self._pos_inv = 1.0 / POSITION_STEP_M
        self._pos_last = len(self._v_pos) - 2

    @classmethod
    def from_profile(cls, profile: SpeedProfile, dt_s: float) -> "ReferenceTable":
        """Resample `profile` every `dt_s` with `resample_profile` (exact for a profile
        of constant-acceleration pieces, such as the planner's 10 m cells)."""
        t0 = float(profile.t_s[0])
        grid = t0 + _grid(profile, dt_s)
        s, v, _ = resample_profile(profile, grid)
        v[-1] = 0.0
        # a held over each step is the step's mean (v is exact at the grid's points): a
        # step that holds a cell boundary then integrates to the reference's own speed.
        a = np.append(np.diff(v) / dt_s, 0.0)
        k = np.clip(np.searchsorted(profile.t_s, grid, side="right") - 1, 0,
                    len(profile.t_s) - 2)
        coast = np.asarray(profile.mode)[k] == COAST_MODE
        coast[-1] = False
        return cls(s.tolist(), v.tolist(), a.tolist(), dt_s, coast.tolist(),
                   np.asarray(profile.s_m, dtype=float).tolist())

    def samples(self) -> tuple[list[float], list[float], list[float], list[bool]]:
        """The grid's (s, v, a, coasting) per step."""
        return self._s, self._v, self._a, self._coast

    def coasting(self, t_s: float) -> bool:
        """True where the reference coasts (the profile's mode: no force, the train runs
        on its own resistance)."""
        i = int(t_s * self._inv) if t_s > 0.0 else 0
        return self._coast[i] if i < self._n else False

    def preview(self, t_s: float, ahead_s: float) -> tuple[float, float, float]:
        """(s(t), v(t), a(t + ahead_s)) in one look-up: the state to track and the
        acceleration to feed forward through a lag."""
        inv = self._inv
        last = self._n - 1
        y = (t_s + ahead_s) * inv
        j = int(y) if y > 0.0 else 0
        a = self._a[j] if j < last else 0.0
        x = t_s * inv
        i = int(x)
        if 0 <= i < last and x >= 0.0:
            f = x - i
            s, v = self._s, self._v
            s0, v0 = s[i], v[i]
            return s0 + f * (s[i + 1] - s0), v0 + f * (v[i + 1] - v0), a
        if x < 0.0:
            return self._s[0], self._v[0], a
        return self.stop_m, 0.0, a

    def speed_at_position(self, s_m: float) -> float:
        """The reference speed where the reference itself passes s_m (linear look-up)."""
        x = (s_m - self._s0) * self._pos_inv
        if x <= 0.0:
            return self._v_pos[0]
        i = int(x)
        if i >= self._pos_last:
            return self._v_pos[self._pos_last]
        v0 = self._v_pos[i]
        return v0 + (x - i) * (self._v_pos[i + 1] - v0)

    def speed_behind(self, s_m: float, v_ref_mps: float, coasting: bool) -> float | None:
        """For a train behind the reference, at s_m, where the reference's speed is
        v_ref_mps: the reference's speed at s_m when it is higher and the reference does not
        coast (it brakes ahead of the train, which then follows that curve in position), else
        None (where it coasts, the train keeps tracking time)."""
        if coasting:
            return None
        v_here = self.speed_at_position(s_m)
        return v_here if v_here > v_ref_mps else None

    def at(self, t_s: float) -> tuple[float, float, float]:
        x = t_s * self._inv
        if x <= 0.0:
            return self._s[0], self._v[0], self._a[0]
        i = int(x)
        if i >= self._n - 1:
            return self.stop_m, 0.0, 0.0
        f = x - i
        s0, v0 = self._s[i], self._v[i]
        return s0 + f * (self._s[i + 1] - s0), v0 + f * (self._v[i + 1] - v0), self._a[i]


def _grid(profile: SpeedProfile, dt_s: float) -> np.ndarray:
    return np.arange(0.0, profile.running_time_s + 0.5 * dt_s, dt_s)


def reference_end_time_s(profile: SpeedProfile, dt_s: float) -> float:
    """`ReferenceTable.from_profile(profile, dt_s).end_time_s` without building the table."""
    return (len(_grid(profile, dt_s)) - 1) * dt_s


def resample_profile(profile: SpeedProfile,
                     t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, v, a) of `profile` at times `t_s`, consistent with its motion between samples.

    `SpeedProfile.at_time` interpolates s linearly in time, which for the planner's profiles
    (10 m cells, several seconds each at low speed) puts the reference position metres off
    its own speed near the stop. Here v is linear in each sample interval (constant
    acceleration) and s its integral, s_k + v_k tau + (v_k+1 - v_k) tau^2 / (2 h), plus a
    linear correction that meets s_k+1 exactly where a profile's samples are not exactly
    consistent. `a` is the profile's acceleration held over the interval, as at_time gives it.
    """
    times, pos, vel = profile.t_s, profile.s_m, profile.v_mps
    t = np.asarray(t_s, dtype=float)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    h = times[k + 1] - times[k]
    safe_h = np.where(h > 0.0, h, 1.0)
    tau = np.clip(t - times[k], 0.0, h)
    v0, v1 = vel[k], vel[k + 1]
    mismatch = pos[k + 1] - pos[k] - 0.5 * (v0 + v1) * h
    s = pos[k] + v0 * tau + (v1 - v0) * tau * tau / (2.0 * safe_h) + mismatch * tau / safe_h
    v = v0 + (v1 - v0) * tau / safe_h
    before, after = t < times[0], t >= times[-1]
    s = np.where(before, pos[0], np.where(after, pos[-1], s))
    v = np.where(before, vel[0], np.where(after, vel[-1], v))
    _, _, a = profile.at_time(t)
    return s, v, a.copy()


class NominalActuator(Protocol):
    """The nominal actuator a controller compensates (Eq. 28)."""

    @property
    def delay_s(self) -> float: ...

    @property
    def lag_s(self) -> float: ...


class Controller(Protocol):
    """What the closed loop and the controller node call: reset, then a step per period."""
    name: str

    @property
    def params(self) -> NominalActuator: ...

    def reset(self) -> None: ...

    def step(self, t_s: float, s_m: float, v_mps: float,
             reference: ReferenceTable) -> Command: ...

    def issued(self, u_mps2: float) -> None:
        """The command sent for the last step was `u_mps2`, lower than `step` answered (the
        supervisor's overspeed guard): what the controller's predictor and observer replay."""


def check_gain(owner: str, name: str, value: float, strict: bool = False) -> None:
    """A finite gain >= 0 (or > 0 when `strict`)."""
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (
        value > 0 if strict else value >= 0)
    require(ok, name, value, f"a finite number {'>' if strict else '>='} 0", owner)


def check_flags(owner: str, params: object, *names: str) -> None:
    """Each field of `names` on `params` is a bool. Read untyped (getattr): compiled, a typed
    read of a value of another type raises TypeError before any check could name it."""
    for name in names:
        value = getattr(params, name)
        require(isinstance(value, bool), name, value, "True or False", owner)


def check_limits(owner: str, max_command_mps2: float, min_command_mps2: float) -> None:
    """ParameterError unless traction limit > 0 > braking limit (both finite)."""
    check_gain(owner, "max_command_mps2", max_command_mps2, strict=True)
    require(math.isfinite(min_command_mps2) and min_command_mps2 < 0, "min_command_mps2",
            min_command_mps2, "a finite braking command < 0 m/s^2", owner)


def check_actuator(owner: str, delay_s: float, lag_s: float, dt_s: float) -> None:
    """The nominal actuator a controller compensates (Eq. 28): T_d >= 0, tau > 0."""
    require(isinstance(delay_s, (int, float)) and math.isfinite(delay_s) and delay_s >= 0,
            "delay_s", delay_s, "a transport delay T_d >= 0 s", owner)
    require(isinstance(lag_s, (int, float)) and math.isfinite(lag_s) and lag_s > 0, "lag_s",
            lag_s, "a lag time constant tau > 0 s", owner)
    require(isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and 0 < dt_s <= 1, "dt_s",
            dt_s, "a control step in (0, 1] s", owner)


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class CommandRange:
    """command_limits() tabulated over speed for envelopes without net limits (the common
    case), so a controller reads its bounds in a few float operations."""

    __slots__ = ("envelope", "hi", "lo", "inv_step", "last", "tabulated", "safe_hi",
                 "safe_lo")

    def __init__(self, envelope: TrainTables) -> None:
        self.envelope = envelope
        trac, brake, self.inv_step, self.last = envelope.speed_tables()
        m = envelope.effective_mass_kg
        self.hi = [f / m for f in trac]
        self.lo = [-f / m for f in brake]
        self.tabulated = not envelope.has_net_limits
        # Inside (safe_lo, safe_hi) every speed allows the command: no look-up needed.
        self.safe_hi = min(self.hi) if self.tabulated else 0.0
        self.safe_lo = max(self.lo) if self.tabulated else 0.0

    def clip(self, u: float, s_m: float, v_mps: float, u_max: float,
             u_min: float) -> tuple[float, bool]:
        """(u clipped to the range at (s, v) and [u_min, u_max], whether it was clipped)."""
        if self.safe_lo < u < self.safe_hi and u_min < u < u_max:
            return u, False
        hi, lo = self.at(s_m, v_mps, u_max, u_min)
        if u > hi:
            return hi, True
        if u < lo:
            return lo, True
        return u, False

    def at(self, s_m: float, v_mps: float, u_max: float, u_min: float) -> tuple[float, float]:
        if not self.tabulated:
            return command_limits(self.envelope, s_m, v_mps, u_max, u_min)
        h = speed_table_value(self.hi, self.inv_step, self.last, v_mps)
        b = speed_table_value(self.lo, self.inv_step, self.last, v_mps)
        return (h if h < u_max else u_max), (b if b > u_min else u_min)


def command_limits(envelope: TrainTables, s_m: float, v_mps: float, u_max: float,
                   u_min: float) -> tuple[float, float]:
    """The command range the nominal drive can deliver at (s, v): F_t,max / (m(1+gamma)) and
    -F_b,max / (m(1+gamma)) (Eq. 2, 4, 29), inside [u_min, u_max]."""
    m = envelope.effective_mass_kg
    if v_mps < 0.0:
        v_mps = 0.0
    hi = envelope.max_traction_n(s_m, v_mps) / m
    lo = -envelope.max_braking_n(s_m, v_mps) / m
    return (hi if hi < u_max else u_max), (lo if lo > u_min else u_min)
