"""PID speed controller with position correction, reference-acceleration feed-forward and
anti-windup: the baseline of Table 9.

    u = a_r(t + T_ff) + k_p e_v + k_i int(e_v) + k_d de_v/dt + k_x e_s,
    e_v = v_r(t) - v,  e_s = s_r(t) - s

A position deficit beyond `catch_up_limit_m`, or beyond k_p/k_x `catch_up_speed_mps` (the
deficit whose position term holds the train that much above the reference speed), is
clipped (a bounded catch-up after a saturation, as in the SMCs); behind the reference where
it brakes, the speed reference is never below the reference's speed at the train's position
(`ReferenceTable.speed_behind`, as in the SMCs). The feed-forward reads the reference `feedforward_preview_s` ahead (a PID in an ATO with a
known actuator delay is given that much); the position term stops the train at the platform.
Anti-windup by conditional integration: the integral stops while the output saturates in the
direction of the error (against the nominal envelope when given), and its contribution is clamped to `integral_limit_mps2`. The
derivative is of the filtered speed error. The ATO functions around it are the SMCs': the
departure against the holding brake and the precision stop (`metro_ato.control.stopping`,
with a Pade predictor of the commands in flight, PIDParams.delay_s/lag_s), coasting where the
reference coasts (zero force and the feedback beyond `coast_dead_zone_mps2`, no feed-forward
and no integration there), and at the platform the shared stopping logic (`at_platform`)
holds the brake. Gains come from the tuning procedure of
`metro_ato.control.tuning` (docs/CONTROL.md), not from the paper, which gives none.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from mypy_extensions import mypyc_attr

from metro_ato.control.base import (
    STATUS_HOLD,
    STATUS_INVALID_INPUT,
    STATUS_OK,
    STATUS_SATURATED,
    Command,
    ReferenceTable,
    at_platform,
    check_flags,
    check_gain,
    check_limits,
    CommandRange,
    check_actuator,
)
from metro_ato.control.predictor import DelayPredictor
from metro_ato.control.stopping import PrecisionStop, PrecisionStopParams
from metro_ato.errors import require
from metro_ato.model.tables import TrainTables


@mypyc_attr(native_class=False)  # a plain Python class: pickles, copies
@dataclass(frozen=True)
class PIDParams:
    """Gains of the PID baseline on speed and position error, with feedforward and anti-windup."""
    kp_per_s: float = 1.0
    ki_per_s2: float = 0.1
    kd: float = 0.0
    kx_per_s2: float = 0.1
    feedforward_preview_s: float = 0.0
    derivative_filter_s: float = 0.5
    integral_limit_mps2: float = 0.4
    max_command_mps2: float = 1.2
    min_command_mps2: float = -1.2
    dt_s: float = 0.01
    standstill_mps: float = 0.05
    catch_up_limit_m: float = 0.5     # a deficit beyond this is made up at a bounded speed
    catch_up_speed_mps: float = 0.08  # ... of at most this much above the reference
    hold_window_m: float = 0.3        # stopping logic shared with the SMCs
    hold_brake_mps2: float = -0.5
    coast_dead_zone_mps2: float = 0.01  # coasting where the reference coasts (smc.py)
    delay_s: float = 0.5              # nominal T_d and tau: the precision stop's predictor
    lag_s: float = 0.1
    exact_delay: bool = True          # the precision stop's predictor (predictor.py)
    stop: PrecisionStopParams = PrecisionStopParams()

    def __post_init__(self) -> None:
        owner = "PIDParams"
        check_actuator(owner, self.delay_s, self.lag_s, self.dt_s)
        for name in ("kp_per_s", "ki_per_s2", "kd", "kx_per_s2", "feedforward_preview_s",
                     "integral_limit_mps2"):
            check_gain(owner, name, getattr(self, name))
        check_gain(owner, "derivative_filter_s", self.derivative_filter_s, strict=True)
        check_flags(owner, self, "exact_delay")
        check_limits(owner, self.max_command_mps2, self.min_command_mps2)
        require(math.isfinite(self.dt_s) and 0 < self.dt_s <= 1, "dt_s", self.dt_s,
                "a control step in (0, 1] s", owner)
        check_gain(owner, "standstill_mps", self.standstill_mps)
        check_gain(owner, "hold_window_m", self.hold_window_m)
        require(isinstance(self.coast_dead_zone_mps2, (int, float))
                and math.isfinite(self.coast_dead_zone_mps2), "coast_dead_zone_mps2",
                self.coast_dead_zone_mps2, "a finite number (< 0: no coasting logic)", owner)
        check_gain(owner, "catch_up_limit_m", self.catch_up_limit_m, strict=True)
        check_gain(owner, "catch_up_speed_mps", self.catch_up_speed_mps, strict=True)
        require(math.isfinite(self.hold_brake_mps2) and
                self.min_command_mps2 <= self.hold_brake_mps2 < 0, "hold_brake_mps2",
                self.hold_brake_mps2, "a braking command in [min_command_mps2, 0)", owner)


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class PIDController:
    """Baseline tracking controller; `step` returns the commanded acceleration."""

    name = "pid"

    def __init__(self, params: PIDParams = PIDParams(),
                 envelope: TrainTables | None = None) -> None:
        self.params = params
        self.envelope = envelope
        self._range = CommandRange(envelope) if envelope is not None else None
        self._alpha_d = 1.0 - math.exp(-params.dt_s / params.derivative_filter_s)
        self._es_max = params.catch_up_limit_m
        if params.kx_per_s2 > 0.0:
            self._es_max = min(self._es_max,
                               params.catch_up_speed_mps * params.kp_per_s / params.kx_per_s2)
        # The ATO's departure and precision stop, shared with the SMCs: they need the
        # commands in flight, which the PID itself does not model.
        self._predictor = DelayPredictor(params.delay_s, params.lag_s, params.dt_s,
                                        params.exact_delay)
        self.stop = PrecisionStop(params.stop, params.delay_s, params.lag_s)
        self.reset()

    def issued(self, u_mps2: float) -> None:
        self._u_prev = u_mps2

    def reset(self) -> None:
        self._integral = 0.0
        self._ev_prev: float | None = None
        self._dev = 0.0
        self._u_prev = 0.0
        self._predictor.reset()
        self.stop.reset()

    def step(self, t_s: float, s_m: float, v_mps: float,
             reference: ReferenceTable) -> Command:
        p = self.params
        sr, vr, a_ff = reference.preview(t_s, p.feedforward_preview_s)
        if (s_m + v_mps + sr + vr + a_ff + t_s) * 0.0 != 0.0:  # a NaN or an infinity
            return _new(Command, (p.min_command_mps2, STATUS_INVALID_INPUT))
        u_max, u_min = p.max_command_mps2, p.min_command_mps2
        u_prev, stop = self._u_prev, self.stop
        if t_s < 0.0:  # on the holding brake before the departure: build up the traction
            self._predictor.update(u_prev)
            return self._command(a_ff + p.ki_per_s2 * self._integral, s_m, 0.0, u_max, u_min)
        if ((stop.engaged and stop.holds(reference.stop_m, s_m, v_mps, p.standstill_mps))
                or at_platform(t_s, s_m, v_mps, reference, p.hold_window_m,
                               p.standstill_mps)):
            self._predictor.update(u_prev)
            self._u_prev = p.hold_brake_mps2
            return _new(Command, (p.hold_brake_mps2, STATUS_HOLD))
        # The precision stop (as in the SMCs); the integral term is the PID's estimate of
        # the resistance it holds against (d_hat = -k_i int e_v).
        d_hat = -p.ki_per_s2 * self._integral if v_mps > p.standstill_mps else 0.0
        s_pred, v_pred = self._predictor.advance(u_prev, s_m, v_mps, d_hat)
        ended = t_s + p.delay_s >= reference.end_time_s
        if (stop.engaged or ended
                or reference.stop_m - s_pred <= stop.params.engage_distance_m):
            s_p, v_p = stop.target_state(s_m, v_mps, s_pred, v_pred,
                                         self._predictor.actuator_ahead_mps2 + d_hat)
            braking = a_ff < 0.0 and not reference.coasting(t_s + p.feedforward_preview_s)
            u = stop.command(reference.stop_m, s_p, v_p, d_hat, braking, ended, u_min,
                             braking and not stop.engaged and stop.brakes_harder_later(
                                 reference.stop_m, sr, vr, reference.end_time_s - t_s))
            if u is not None:
                return self._command(u, s_p, v_p, u_max, u_min)
        es = sr - s_m
        ref_coasts = reference.coasting(t_s + p.feedforward_preview_s)
        if es > 0.0:  # behind: never slower than the reference where the train is
            v_here = reference.speed_behind(s_m, vr, ref_coasts)
            if v_here is not None:
                vr, es = v_here, 0.0
        ev = vr - v_mps
        if self._ev_prev is not None:
            self._dev += self._alpha_d * ((ev - self._ev_prev) / p.dt_s - self._dev)
        self._ev_prev = ev
        ki_int = p.ki_per_s2 * self._integral
        if es > self._es_max:  # far behind: catch up without overspeeding
            es = self._es_max
        u = p.kp_per_s * ev + p.kd * self._dev + p.kx_per_s2 * es  # the feedback
        dz = p.coast_dead_zone_mps2
        coasting = dz >= 0.0 and ref_coasts
        if es >= self._es_max:
            dz = 0.0  # far behind: the bounded catch-up, even where the reference coasts
        if coasting:  # zero force, the feedback beyond the dead zone (as the SMCs)
            u = u - dz if u > dz else u + dz if u < -dz else 0.0
        else:
            u += a_ff + ki_int
        status = STATUS_OK
        if self._range is not None:
            u, clipped = self._range.clip(u, s_m, v_mps, u_max, u_min)
            if clipped:
                status = STATUS_SATURATED
        elif u > u_max:
            u, status = u_max, STATUS_SATURATED
        elif u < u_min:
            u, status = u_min, STATUS_SATURATED
        if not coasting and not (status == STATUS_SATURATED and (ev > 0) == (u > 0)):
            self._integral += ev * p.dt_s
            if p.ki_per_s2 > 0.0:
                cap = p.integral_limit_mps2 / p.ki_per_s2
                self._integral = min(max(self._integral, -cap), cap)
        self._u_prev = u
        return _new(Command, (u, status))

    def _command(self, u: float, s_m: float, v_mps: float, u_max: float,
                 u_min: float) -> Command:
        """u inside what the drive can deliver at (s, v), remembered for the predictor."""
        if self._range is not None:
            u, clipped = self._range.clip(u, s_m, v_mps, u_max, u_min)
        else:
            clipped = not u_min <= u <= u_max
            u = u_max if u > u_max else u_min if u < u_min else u
        self._u_prev = u
        return _new(Command, (u, STATUS_SATURATED if clipped else STATUS_OK))


_new = tuple.__new__  # Command(...) without the slow NamedTuple constructor
