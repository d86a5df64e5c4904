"""Precision stop: position-based target-point braking for the end of the trip (not in the
paper; Sec. 6.5 only reports the stop error).

Tracking the reference in time leaves the stop to chance: a train a little behind or ahead at
the start of the final brake is braked towards where the *reference* is, and a small time
offset becomes a stop error (or a stop short of the platform and a creep). In the last
`engage_distance_m` while the reference brakes (its acceleration is negative outside its
coasting mode: a reference that coasts slowly into the last metres engages where its final
brake begins), or wherever the train is when the reference has ended (a late train), the
ATO therefore stops tracking time and brakes to the stopping point. A constant-deceleration
curve through the train takes 2 d_p / v_p to the stop; where the reference's own brake is
harder at its end (the braking envelope rising at low speed) that is longer than the
reference has left, and the stop would arrive late: the ATO then keeps tracking time and
engages where, on the reference itself, the curve's time no longer exceeds the remaining
time (`brakes_harder_later`: a property of the reference, so a late train is not kept from
its stop):

    at engagement:  b = v_p^2 / (2 d_p),  d_p = stop - s_p        (the curve through the train)
    v*(s) = sqrt(2 b (stop - s))                                  (braking curve to the stop)
    u = -b v_p / v*(s_p) + k_v (v*(s_p) - v_p) - d_hat

(s_p, v_p) is the state the command will meet: the controller's prediction at t + T_d
(commands in flight through the delay, metro_ato.control.predictor) carried on by the lag tau
at the acceleration then in force, and cut at the standstill when the prediction stops
within the horizon. The feed-forward -b v_p / v* is the curve's deceleration at the train's
speed (so a train that stands short of the stop, v_p = 0, is not braked but pulled on by the
speed term: a controlled creep instead of a stall). A standing train within
`stop_tolerance_m` before the stop, or past it, gets the holding brake.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from mypy_extensions import mypyc_attr

from metro_ato.control.base import check_flags, check_gain
from metro_ato.errors import require


@mypyc_attr(native_class=False)  # a plain Python class: pickles, copies
@dataclass(frozen=True)
class PrecisionStopParams:
    """Where the controller starts stopping on the stopping point; its deceleration range."""
    engage_distance_m: float = 25.0     # switch from time tracking to the stopping point
    speed_gain_per_s: float = 0.8       # k_v
    min_deceleration_mps2: float = 0.15
    max_deceleration_mps2: float = 1.0
    stop_tolerance_m: float = 0.03      # a standing train this close before the stop is held
    timing_tolerance: float = 0.02      # brakes_harder_later: share of the remaining time
    enabled: bool = True

    def __post_init__(self) -> None:
        owner = "PrecisionStopParams"
        check_flags(owner, self, "enabled")
        check_gain(owner, "engage_distance_m", self.engage_distance_m, strict=True)
        check_gain(owner, "speed_gain_per_s", self.speed_gain_per_s)
        check_gain(owner, "min_deceleration_mps2", self.min_deceleration_mps2, strict=True)
        require(math.isfinite(self.max_deceleration_mps2)
                and self.max_deceleration_mps2 >= self.min_deceleration_mps2,
                "max_deceleration_mps2", self.max_deceleration_mps2,
                "a deceleration >= min_deceleration_mps2", owner)
        check_gain(owner, "stop_tolerance_m", self.stop_tolerance_m)
        check_gain(owner, "timing_tolerance", self.timing_tolerance)
        check_flags(owner, self, "enabled")


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class PrecisionStop:
    """Target-point braking; `command(...)` returns None while not engaged."""

    __slots__ = ("params", "lag_s", "horizon_s", "engaged", "deceleration_mps2")

    def __init__(self, params: PrecisionStopParams, delay_s: float, lag_s: float) -> None:
        self.params = params
        self.horizon_s = delay_s
        self.lag_s = lag_s
        self.reset()

    def reset(self) -> None:
        self.engaged = False
        self.deceleration_mps2 = 0.0

    def target_state(self, s_m: float, v_mps: float, s_pred: float, v_pred: float,
                     a_ahead: float) -> tuple[float, float]:
        """(s_p, v_p): the predicted state at t + T_d carried on over the lag at `a_ahead`;
        a prediction that stops within the horizon is cut at its standstill."""
        if v_pred <= 0.0:  # stops within T_d: where, at the mean deceleration over T_d
            decel = (v_mps - v_pred) / self.horizon_s if self.horizon_s > 0.0 else 0.0
            if decel > 1e-6:
                return s_m + v_mps * v_mps / (2.0 * decel), 0.0
            return s_pred, 0.0
        tau = self.lag_s
        v_end = v_pred + a_ahead * tau
        if v_end <= 0.0 and a_ahead < 0.0:
            return s_pred - v_pred * v_pred / (2.0 * a_ahead), 0.0
        return s_pred + (v_pred + 0.5 * a_ahead * tau) * tau, v_end

    def command(self, stop_m: float, s_p: float, v_p: float, d_hat: float,
                braking_reference: bool, reference_ended: bool,
                u_min: float, keep_timing: bool = False) -> float | None:
        """The stopping command, or None while the train is not yet in the final approach
        (within `engage_distance_m` while the reference brakes, unless `keep_timing`
        (`brakes_harder_later`); or anywhere once the reference has ended: a late train is
        driven to the stop, not left short of it)."""
        p = self.params
        d = stop_m - s_p
        if not self.engaged:
            if not p.enabled:
                return None
            if not reference_ended:
                if not (braking_reference and d <= p.engage_distance_m):
                    return None
                if keep_timing:
                    return None
            self.engaged = True
            b = v_p * v_p / (2.0 * d) if d > 0.0 else p.max_deceleration_mps2
            self.deceleration_mps2 = min(max(b, p.min_deceleration_mps2),
                                         p.max_deceleration_mps2)
        b = self.deceleration_mps2
        if d <= 0.0:
            return u_min if v_p > 0.0 else -b
        v_star = math.sqrt(2.0 * b * d)
        feed = -b * v_p / v_star
        u = feed + p.speed_gain_per_s * (v_star - v_p) - d_hat
        return u if u > u_min else u_min

    def brakes_harder_later(self, stop_m: float, s_ref_m: float, v_ref_mps: float,
                            remaining_s: float) -> bool:
        """True while the reference itself (at s_ref_m, v_ref_mps, `remaining_s` before its
        end) takes less time to its stop than a constant deceleration would, 2 d / v: its
        brake is harder at the end, and a stop on the constant curve would arrive late."""
        d = stop_m - s_ref_m
        return (v_ref_mps > 0.0 and d > 0.0 and remaining_s > 0.0
                and 2.0 * d > v_ref_mps * remaining_s * (1.0 + self.params.timing_tolerance))

    def holds(self, stop_m: float, s_m: float, v_mps: float, standstill_mps: float) -> bool:
        """A standing train at the stop (within the tolerance before it, or past it)."""
        return (self.engaged and v_mps <= standstill_mps
                and stop_m - s_m <= self.params.stop_tolerance_m)
