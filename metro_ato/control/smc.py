"""Terminal sliding mode tracking controllers: STSMC, ATSMC (Eq. 35-52) and ATSMC+DOB
(Eq. 53-57), one class whose variants differ by parameters, not by copies.

Errors at the predicted time t + T_d (Eq. 35; `metro_ato.control.predictor`: the commands in
flight, T_d late, or the paper's Pade model of Eq. 32-34 with `exact_delay` False):
    e1 = x - x_r,  e2 = v - v_r,   de1/dt = e2,  de2/dt = a_c + d - dv_r/dt       (Eq. 36)
Nonsingular terminal sliding surface, p, q positive odd, 1 < p/q < 2:
    s_m = beta e1 + e2^(p/q)                                                    (Eq. 37)
Control, with e2^r read as sign(e2)|e2|^r (p, q odd make the paper's power odd):
    u = a_ff - d_hat - (q/p) beta e2^(2 - p/q) - k sat(s_m / phi)             (Eq. 44-48, 52)
a_ff = dv_r/dt read tau beyond t + T_d (inverts the lag on the known reference). With this u,
ds_m/dt = -(p/q)|e2|^(p/q-1) (k sat(s_m/phi) + d_hat - d): s_m reaches the boundary layer in
finite time when k > |d - d_hat| (Eq. 46-47), then e1, e2 go to zero in finite time on the
surface (the terminal property).
Disturbance estimate d_hat (d = -(a + b v + c v^2) - W, Eq. 30):
    STSMC:      d_hat = 0 (k must cover the whole resistance, D_max)
    ATSMC:      d_hat = -(a_hat + b_hat v + c_hat v^2), adapted by Eq. 51:
                da_hat/dt = -l7 g s_m, db_hat/dt = -l8 g s_m v, dc_hat/dt = -l9 g s_m v^2,
                g = (p/q)|e2|^(p/q-1) (sign convention of this code: u adds +a_hat)
    ATSMC+DOB:  d_hat = DOB estimate (Eq. 53-57) plus the adapted part for what it misses;
                with the nominal tables given, the known line resistance is fed forward at
                the predicted position and the DOB estimates the rest (dob.py); the
                feed-forward reads the line's jumps as the reference's cells book them
                (their mean over each cell, `LineResistance`), so the command holds the
                plan's force across a step of the resistance inside a cell instead of
                stepping with it there (the observer and the prediction read the line as
                it is).

Departures from the paper (its derivation is garbled, docs/MODEL.md):
- q1..q3 are not put into u as in Eq. 45: that inverts the non-minimum-phase Pade zero and
  is unstable; they drive the predictor instead (same model, stable use), and by default
  the predictor delays the commands exactly instead (the controller has them; the Pade
  model errs after each change of the command). q1..q6 are not adapted: the paper itself
  takes T_d and tau as known constants (Sec. 5.1).
- Lag shaping (ATSMC+DOB, `shape_lag`): the plan's force (its acceleration plus the known
  resistance it books, zero where it coasts) is fed forward as its mean over +-tau through
  the exact inverse of the lag, and the errors are taken against the plan moved by what that
  mean does to it (`lag_shaping`): a step of the plan's force reaches the train as a ramp
  centred on it, and the transient of reading it tau ahead is not corrected as an error.
- W(t) (the grade) is not differentiated (its derivatives are impulses at gradient changes);
  the adapted constant a_hat absorbs it, the DOB estimates it directly.
- Fractional powers are linear inside |e2| < `power_band_mps` (continuous at the band edge):
  |e2|^(2 - p/q) has an infinite slope at 0, which a sampled loop turns into chattering.
- With the nominal envelope given, the command is clipped to what the drive can deliver at
  the predicted state; otherwise the observer would read the saturation as a disturbance and
  wind up (a DOB needs the true input).
- Behind the reference (e1 < 0) where it brakes, the speed reference is never below the
  reference's speed where the train will be (`ReferenceTable.speed_behind`): a late
  train does not brake for the final stop (or a lower limit) before it reaches the
  reference's braking curve, and on that curve it follows it in position (no catch-up while
  braking). Where the reference coasts its speed falls with position too, but there the train
  keeps tracking time: following the coast in position would carry a deficit to the stop.
- A position deficit beyond `catch_up_limit_m`, or beyond what makes the surface ask for more
  than `catch_up_speed_mps` above the reference, is clipped in s_m: after a long saturation
  (a reference at the envelope) the train catches up at a bounded speed excess instead of
  overspeeding towards the safety limit. Being ahead is never clipped (slowing is safe).
- Departure (not in the paper): before the timetabled departure (t < 0) the train stands on
  its holding brake; the controller sends the reference's acceleration ahead plus its
  resistance estimate (feed-forward only) so that the traction effort has built up through
  T_d and tau when the brake releases at t = 0 (see closed_loop).
- Precision stop (not in the paper, `metro_ato.control.stopping`): in the last metres the
  controller brakes to the stopping point instead of tracking time. As a fallback, past the
  end of the reference a train at rest within `hold_window_m` of the stop gets the holding
  brake instead of creeping on.
- Coasting (not in the paper): where the reference coasts (its mode, read tau beyond
  t + T_d), the command is zero force less the observer's estimate of what the nominal model
  misses, plus only the feedback beyond `coast_dead_zone_mps2` (all of it for a train at the
  catch-up bound); the plan's acceleration is not fed forward there (the planner's cells
  coast on the gradient at their start, not on the train's) and nothing is adapted.
- Adaptation uses projection onto bounds (from the train's largest resistance,
  metro_ato.control.registry.train_settings) and stops at standstill (the brake holds the
  train, there is nothing to learn).
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

from mypy_extensions import mypyc_attr
import numpy as np

from metro_ato.control.base import (
    STATUS_HOLD,
    STATUS_INVALID_INPUT,
    STATUS_OK,
    STATUS_SATURATED,
    ReferenceTable,
    at_platform,
    check_actuator,
    check_flags,
    check_gain,
    Command,
    CommandRange,
    check_limits,
)
from metro_ato.control.dob import DisturbanceObserver
from metro_ato.control.predictor import DelayPredictor
from metro_ato.control.stopping import PrecisionStop, PrecisionStopParams
from metro_ato.errors import require
from metro_ato.model.tables import TrainTables
from metro_ato.plant.actuator import lag_factor


@mypyc_attr(native_class=False)  # a plain Python class: pickles, copies
@dataclass(frozen=True)
class TerminalSlidingModeParams:
    """Nominal plant (T_d, tau), sliding surface (Eq. 37) and reaching law (Eq. 44)."""
    delay_s: float = 0.5              # nominal T_d (Eq. 28)
    lag_s: float = 0.1                # nominal tau
    dt_s: float = 0.01
    beta_per_s: float = 0.5           # Eq. 37
    p: int = 7                        # Eq. 37, positive odd
    q: int = 5
    switching_gain_mps2: float = 0.3  # k (Eq. 44)
    boundary_layer: float = 0.3       # phi (Eq. 52), in units of s_m
    power_band_mps: float = 0.05
    adaptive: bool = False
    adaptation_rates: tuple[float, float, float] = (0.02, 0.0, 0.0)  # l7, l8, l9 (Eq. 51)
    a_hat_bounds_mps2: tuple[float, float] = (-0.5, 0.5)
    b_hat_bounds_per_s: tuple[float, float] = (-0.02, 0.02)
    c_hat_bounds_per_m: tuple[float, float] = (-0.002, 0.002)
    predict: bool = True              # delay predictor (predictor.py); False: no compensation
    max_command_mps2: float = 1.2
    min_command_mps2: float = -1.2
    standstill_mps: float = 0.05
    catch_up_limit_m: float = 0.5     # a deficit beyond this is made up at a bounded speed
    catch_up_speed_mps: float = 0.08  # ... of at most this much above the reference
    hold_window_m: float = 0.3        # stopping logic: hold the brake within this of the stop
    hold_brake_mps2: float = -0.5
    # Where the reference coasts the train coasts too (zero force, no feed-forward of the
    # plan's acceleration), corrected only by the feedback beyond this dead zone; < 0: off.
    coast_dead_zone_mps2: float = 0.01
    exact_delay: bool = True          # predictor: the commands T_d late; False: Pade (Eq. 32-34)
    # With the line resistance known (ATSMC+DOB): the plan's force fed forward through the
    # lag as its centred mean over +-tau (`lag_shaping`) instead of read tau ahead, the
    # errors taken against the plan under the same mean ...
    shape_lag: bool = True
    # ... and, with shape_lag, against the speed by which the plan's force runs the train off
    # the plan inside its cells (`line_speed_offsets`); both are choices of the tuning search
    # (registry.TUNED holds what it chose)
    follow_line: bool = False
    stop: PrecisionStopParams = PrecisionStopParams()

    def __post_init__(self) -> None:
        owner = "TerminalSlidingModeParams"
        check_actuator(owner, self.delay_s, self.lag_s, self.dt_s)
        check_gain(owner, "beta_per_s", self.beta_per_s, strict=True)
        for name in ("p", "q"):
            value = getattr(self, name)
            require(isinstance(value, int) and value > 0 and value % 2 == 1, name, value,
                    "a positive odd integer", owner)
        require(1.0 < self.p / self.q < 2.0, "p/q", f"{self.p}/{self.q}",
                "a ratio strictly between 1 and 2 (Eq. 37)", owner)
        check_gain(owner, "switching_gain_mps2", self.switching_gain_mps2)
        check_gain(owner, "boundary_layer", self.boundary_layer, strict=True)
        check_gain(owner, "power_band_mps", self.power_band_mps, strict=True)
        check_flags(owner, self, "adaptive", "predict", "exact_delay", "shape_lag", "follow_line")
        require(len(self.adaptation_rates) == 3, "adaptation_rates", self.adaptation_rates,
                "three rates (l7, l8, l9)", owner)
        for i, rate in enumerate(self.adaptation_rates):
            check_gain(owner, f"adaptation_rates[{i}]", rate)
        for name in ("a_hat_bounds_mps2", "b_hat_bounds_per_s", "c_hat_bounds_per_m"):
            lo, hi = getattr(self, name)
            require(math.isfinite(lo) and math.isfinite(hi) and lo <= 0.0 <= hi, name,
                    (lo, hi), "finite bounds (low <= 0 <= high)", owner)
        check_limits(owner, self.max_command_mps2, self.min_command_mps2)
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
class TerminalSlidingModeController:
    """STSMC / ATSMC / ATSMC+DOB (see the module docstring); `observer` makes it +DOB."""

    __slots__ = ("params", "observer", "envelope", "_range", "name", "_horizon", "_predictor",
                 "_r", "_k", "_a_only", "_l7", "_a_lo", "_a_hi", "_u_prev", "a_hat", "b_hat",
                 "c_hat", "surface", "_lag", "stop", "_known", "_engage_m", "_booked",
                 "_booked_cells", "_shaped", "_shape", "_shape_inv")

    def __init__(self, params: TerminalSlidingModeParams = TerminalSlidingModeParams(),
                 observer: DisturbanceObserver | None = None, name: str | None = None,
                 envelope: TrainTables | None = None) -> None:
        self.params = params
        self.observer = observer
        self.envelope = envelope
        self._range = CommandRange(envelope) if envelope is not None else None
        self.name = name or ("atsmc-dob" if observer else "atsmc" if params.adaptive
                             else "stsmc")
        self._horizon = params.delay_s if params.predict else 0.0
        self._lag = params.lag_s
        self._predictor = DelayPredictor(self._horizon, params.lag_s, params.dt_s,
                                        params.exact_delay)
        r = params.p / params.q
        self._r = r
        band = params.power_band_mps
        l7, l8, l9 = params.adaptation_rates
        self._a_only, self._l7 = (l8 == 0 and l9 == 0), l7
        self._a_lo, self._a_hi = params.a_hat_bounds_mps2
        self.stop = PrecisionStop(params.stop, self._horizon, params.lag_s)
        self._engage_m = params.stop.engage_distance_m if params.stop.enabled else -math.inf
        # Without an envelope every command inside [u_min, u_max] is deliverable.
        rng = self._range
        safe_lo, safe_hi = (rng.safe_lo, rng.safe_hi) if rng is not None else (-math.inf,
                                                                               math.inf)
        # Constants of the step loop, unpacked once per step.
        self._k = (params.beta_per_s, r, 2.0 - r, params.q / params.p * params.beta_per_s,
                   band, band ** (r - 1.0), band ** (1.0 - r), params.switching_gain_mps2,
                   1.0 / params.boundary_layer, params.standstill_mps, params.max_command_mps2,
                   params.min_command_mps2, params.adaptive, params.dt_s,
                   self._catch_up_m(params, r), self._horizon, self._lag, r - 1.0,
                   self._engage_m, safe_lo, safe_hi, params.coast_dead_zone_mps2)
        # The known line resistance (DOB with the line known, module docstring).
        self._known = (LineResistance(envelope) if observer is not None
                       and envelope is not None else None)
        # ... as the reference's cells book it (`_known_for`), rebuilt for a new reference.
        self._booked: LineResistance | None = self._known
        self._booked_cells: list[float] = []
        # ... and the lag shaping of the reference's force (`_shape_for`), per reference.
        self._shaped: ReferenceTable | None = None
        self._shape: LagShaping | None = None
        self._shape_inv = 0.0
        self.reset()

    @staticmethod
    def _catch_up_m(params: TerminalSlidingModeParams, r: float) -> float:
        """The clip of e1: on the surface, beta e1 = -e2^(p/q), so a deficit of e1_max is
        made up at e2 = catch_up_speed_mps (or less, with catch_up_limit_m)."""
        c, band = params.catch_up_speed_mps, params.power_band_mps
        power = c * band ** (r - 1.0) if c < band else c ** r
        return min(params.catch_up_limit_m, power / params.beta_per_s)

    def issued(self, u_mps2: float) -> None:
        self._u_prev = u_mps2

    def reset(self) -> None:
        self._predictor.reset()
        self.stop.reset()
        if self.observer is not None:
            self.observer.reset()
        self._u_prev = 0.0
        self.a_hat = self.b_hat = self.c_hat = 0.0
        self.surface = 0.0

    def step(self, t_s: float, s_m: float, v_mps: float,
             reference: ReferenceTable) -> Command:
        (beta, r, r_eq, c_eq, band, band_r, band_eq, k_sw, inv_phi, still, u_max, u_min,
         adaptive, dt, e1_max, horizon, lag, r_m1, engage_m, safe_lo, safe_hi,
         coast_dz) = self._k
        t_pred = t_s + horizon
        sr, vr, a_ff = reference.preview(t_pred, lag)
        if (s_m + v_mps + sr + vr + a_ff + t_s) * 0.0 != 0.0:  # a NaN or an infinity
            return _new(Command, (u_min, STATUS_INVALID_INPUT))
        u_prev = self._u_prev
        known = self._known
        d_known = known.at(s_m, v_mps) if known is not None else 0.0
        obs = self.observer
        if obs is None:
            d_hat = d_obs = 0.0
        else:
            d_hat = d_obs = obs.update(u_prev, v_mps, d_known)
            if known is not None:
                d_hat += d_known
        stop = self.stop
        if t_s < 0.0:  # on the holding brake before the departure: build up the traction
            self._predictor.update(u_prev)
            return self._departure(a_ff - d_hat, s_m, u_max, u_min)
        ended = t_pred >= reference.end_time_s
        stop_m = reference.stop_m
        if ((stop.engaged and stop.holds(stop_m, s_m, v_mps, still))
                or (ended and v_mps <= still
                    and at_platform(t_pred, s_m, v_mps, reference,
                                    self.params.hold_window_m, still))):
            self._predictor.update(u_prev)
            self._u_prev = self.params.hold_brake_mps2
            return _new(Command, (self._u_prev, STATUS_HOLD))
        if adaptive:
            d_hat -= self.a_hat if self._a_only else (
                self.a_hat + (self.b_hat + self.c_hat * v_mps) * v_mps)
        # At rest the brake holds the train: resistance cannot move it, nor can it roll back.
        # The command sent last step is now in flight; then predict over T_d, with the known
        # resistance over the path ahead at the present speed (`LineResistance.path_means`).
        if v_mps <= still:
            d_move = d_move_s = 0.0
        elif known is not None and horizon > 0.0:
            mean, weighted = known.path_means(s_m, v_mps * horizon, v_mps)
            d_move, d_move_s = d_hat + mean - d_known, d_hat + weighted - d_known
        else:
            d_move = d_move_s = d_hat
        predictor = self._predictor
        s_pred, v_pred = predictor.advance(u_prev, s_m, v_mps, d_move, d_move_s)
        if stop.engaged or ended or stop_m - s_pred <= engage_m:
            s_p, v_p = stop.target_state(s_m, v_mps, s_pred, v_pred,
                                         predictor.actuator_ahead_mps2 + d_move)
            braking = a_ff < 0.0 and not reference.coasting(t_pred + lag)
            u = stop.command(stop_m, s_p, v_p, d_hat, braking, ended, u_min,
                             braking and not stop.engaged and stop.brakes_harder_later(
                                 stop_m, sr, vr, reference.end_time_s - t_pred))
            if u is not None:
                return self._clipped(u, s_p, v_p, u_max, u_min)
        if v_pred < 0.0:
            v_pred = 0.0
        if s_pred < s_m:
            s_pred = s_m
        booked = self._known_for(reference)
        if booked is not None:  # the known resistance where the command will act, as the
            # reference's cells book it: read, as a_ff is, tau beyond t + T_d (so the plan's
            # force per cell is fed forward, and a cell boundary moves both at once)
            d_hat += booked.at(s_pred + v_pred * lag, v_pred) - d_known
        shaping = 0.0
        if booked is not None and self.params.shape_lag:  # track the reference as the lag
            # delivers it (`lag_shaping`)
            shape = self._shape_for(reference, booked)
            i = int(t_pred * self._shape_inv)
            if 0 <= i < len(shape.command_mps2):
                shaping = shape.command_mps2[i]
                sr += shape.position_m[i]
                vr += shape.speed_mps[i]
        e1 = s_pred - sr
        dz = coast_dz
        ref_coasts = reference.coasting(t_pred + lag)
        if e1 < 0.0:  # behind: never slower than the reference where the train will be
            v_here = reference.speed_behind(s_pred, vr, ref_coasts)
            if v_here is not None:
                vr, e1 = v_here, 0.0
            elif e1 < -e1_max:  # far behind (after a saturation): catch up, bounded
                e1 = -e1_max
                dz = 0.0  # ... even where the reference coasts
        e2 = v_pred - vr
        ae2 = e2 if e2 >= 0.0 else -e2
        if ae2 < band:  # linear band of the fractional powers
            pow_r, pow_eq = e2 * band_r, e2 * band_eq
        else:
            pow_r, pow_eq = ae2 ** r, ae2 ** r_eq
            if e2 < 0.0:
                pow_r, pow_eq = -pow_r, -pow_eq
        surface = beta * e1 + pow_r
        sat = surface * inv_phi
        sat = 1.0 if sat > 1.0 else -1.0 if sat < -1.0 else sat
        u = -c_eq * pow_eq - k_sw * sat  # the feedback
        coasting = coast_dz >= 0.0 and ref_coasts
        if coasting:  # zero force, what the model misses, feedback beyond the dead zone
            u = (u - dz if u > dz else u + dz if u < -dz else 0.0) - d_obs
        else:
            u += a_ff - d_hat
        u += shaping
        if safe_lo < u < safe_hi and u_min < u < u_max:
            status = STATUS_OK  # inside the envelope at every speed: no look-up
        else:
            rng = self._range
            if rng is not None:  # what the drive can deliver when the command acts
                u, clipped = rng.clip(u, s_pred, v_pred, u_max, u_min)
                status = STATUS_SATURATED if clipped else STATUS_OK
            elif u > u_max:
                u, status = u_max, STATUS_SATURATED
            elif u < u_min:
                u, status = u_min, STATUS_SATURATED
            else:
                status = STATUS_OK
        if adaptive and v_mps > still and status is STATUS_OK and not coasting:
            step = r * (band_r if ae2 < band else ae2 ** r_m1) * surface * dt
            if self._a_only:
                a_hat = self.a_hat - self._l7 * step
                self.a_hat = self._a_lo if a_hat < self._a_lo else (
                    self._a_hi if a_hat > self._a_hi else a_hat)
            else:
                self._adapt(step, v_mps)
        self.surface = surface
        self._u_prev = u
        return _new(Command, (u, status))

    def _clipped(self, u: float, s_m: float, v_mps: float, u_max: float,
                 u_min: float) -> Command:
        """Command u inside what the drive can deliver at (s, v) (no adaptation)."""
        rng = self._range
        if rng is not None:
            u, clipped = rng.clip(u, s_m, v_mps, u_max, u_min)
        else:
            clipped = not u_min <= u <= u_max
            u = u_max if u > u_max else u_min if u < u_min else u
        self._u_prev = u
        return _new(Command, (u, STATUS_SATURATED if clipped else STATUS_OK))

    def _known_for(self, reference: ReferenceTable) -> LineResistance | None:
        """The known resistance over the reference's cells (`LineResistance` with
        `cells_s_m`): the plan's force per cell is then fed forward as the plan booked it,
        and a step of the resistance inside a cell does not step the command."""
        known, envelope = self._known, self.envelope
        if known is None or envelope is None:
            return known
        cells = reference.cells_s_m
        if cells is not self._booked_cells:
            self._booked_cells = cells
            self._booked = LineResistance(envelope, cells) if len(cells) >= 2 else known
        return self._booked

    def _shape_for(self, reference: ReferenceTable, booked: "LineResistance") -> "LagShaping":
        """The lag shaping of `reference` (`lag_shaping` of the force per mass its cells
        book, zero where it coasts), per step of its grid; built once per reference."""
        shape = self._shape
        if reference is not self._shaped or shape is None:
            s, v, a, coast = reference.samples()
            force = [0.0 if c else a_k - booked.at(s_k, v_k)
                     for s_k, v_k, a_k, c in zip(s, v, a, coast)]
            # Standing at the start (the holding brake, then the departure's built-up
            # traction: a step at t = 0, closed_loop) and at rest at the end, the train has
            # the force of its first and last moving step: no step of f to spread there.
            first = next((k for k in range(len(force) - 1) if v[k + 1] > 0.0), 0)
            force[:first] = [force[first]] * first
            if len(force) >= 2:
                force[-1] = force[-2]
            shape = lag_shaping(force, s, v, self._lag, reference.dt_s)
            known = self._known
            if known is not None and self.params.follow_line:
                extra = line_speed_offsets(s, v, reference.cells_s_m, known, booked)
                shape = LagShaping(shape.command_mps2, shape.position_m,
                                   [x + y for x, y in zip(shape.speed_mps, extra)])
            self._shape, self._shape_inv, self._shaped = shape, 1.0 / reference.dt_s, reference
        return shape

    def _departure(self, a_ff: float, s_m: float, u_max: float, u_min: float) -> Command:
        """Before t = 0: the reference's acceleration plus the resistance estimate (what the
        drive must deliver), as far as the drive can at rest."""
        return self._clipped(a_ff, s_m, 0.0, u_max, u_min)

    def _adapt(self, step: float, v_mps: float) -> None:
        """Eq. 51 with projection onto the bounds; `step` = g s_m dt."""
        p = self.params
        l7, l8, l9 = p.adaptation_rates
        lo, hi = p.a_hat_bounds_mps2
        self.a_hat = min(max(self.a_hat - l7 * step, lo), hi)
        if l8:
            lo, hi = p.b_hat_bounds_per_s
            self.b_hat = min(max(self.b_hat - l8 * step * v_mps, lo), hi)
        if l9:
            lo, hi = p.c_hat_bounds_per_m
            self.c_hat = min(max(self.c_hat - l9 * step * v_mps * v_mps, lo), hi)


@mypyc_attr(native_class=False)
@dataclass(frozen=True)
class LagShaping:
    """Per step k of a reference's grid: the correction of the feed-forward read tau ahead,
    and the offsets of the position and speed the train then follows (`lag_shaping`)."""
    command_mps2: list[float]
    position_m: list[float]
    speed_mps: list[float]


def lag_shaping(force: list[float], s_m: list[float], v_mps: list[float], lag_s: float,
                dt_s: float) -> LagShaping:
    """The plan's force fed forward through the lag as its centred mean.

    `force` [m/s^2]: the force per mass f a reference asks for, held over each step of its
    grid (dt_s); `s_m`, `v_mps`: its position and speed at the grid's points. Fed forward at
    t + T_d as f(t + tau), a step of f reaches the train through the lag (Eq. 28) early by tau
    with an exponential tail: a transient that the feedback corrects as if it were an error,
    after which the train runs off the plan and brakes the difference away. Here the train is
    given z = M f instead, M the mean over [t - tau, t + tau] (the 2 h + 1 samples centred on
    each, h = tau / dt, the ends at half weight), so that a step of f arrives as a ramp
    centred on it, and the command is the exact inverse of the sampled lag (`lag_factor`:
    z_k = z_k-1 + alpha (u_k - z_k-1)). Per step k of the predicted time:
        command_k = z_k-1 + (z_k - z_k-1) / alpha - f_k+h   (a correction of f(t + tau))
    and the position and speed the train then follows are the plan's under the same mean,
    M s and M v (the response to M f is M v): offsets of M s - s and M v - v. The speed's
    vanishes wherever the plan's acceleration is constant; the position's is then
    a tau^2 / 6 (the mean of a parabola): a bias of up to 3 cm at tau = 0.4 s and the
    bundled trains' accelerations, where the double integral of M f - f would be exact but
    carries any error at the series' ends on to the stop. Each series is continued by its
    first and last values.
    """
    n = len(force)
    h = int(round(lag_s / dt_s))
    if h <= 0 or n == 0:
        zero = [0.0] * n
        return LagShaping(zero, zero, zero)
    f = _padded(force, h)
    z = _centred_mean(f, h)
    before = np.concatenate((z[:1], z[:-1]))
    command = before + (z - before) / lag_factor(lag_s, dt_s) - f[2 * h:]
    s, v = _padded(s_m, h), _padded(v_mps, h)
    return LagShaping(command.tolist(), (_centred_mean(s, h) - s[h:-h]).tolist(),
                      (_centred_mean(v, h) - v[h:-h]).tolist())


def line_speed_offsets(s_m: list[float], v_mps: list[float], cells_s_m: list[float],
                       known: "LineResistance", booked: "LineResistance") -> list[float]:
    """The speed by which a train given the plan's force runs off the plan inside its cells.

    The plan books each cell's line resistance as its mean (`booked`); the train meets it
    where it is (`known`). Under the plan's force the two differ in kinetic energy per mass
    by the work of the difference since the cell's start, which is zero again at the cell's
    end: v_train = sqrt(v^2 + 2 W) at the grid's points."""
    n = len(s_m)
    out = [0.0] * n
    edges = sorted(cells_s_m)
    c = 0
    work = 0.0
    for k in range(n - 1):
        s0 = s_m[k]
        while c < len(edges) and edges[c] <= s0:  # a new cell: the energies agree again
            c += 1
            work = 0.0
        v = v_mps[k]
        e = v * v + 2.0 * work
        out[k] = (math.sqrt(e) if e > 0.0 else 0.0) - v
        work += (known.at(s0, v) - booked.at(s0, v)) * (s_m[k + 1] - s0)
    return out


def _padded(x: list[float], h: int) -> np.ndarray:
    """`x` with h copies of its first value before it and of its last after it."""
    return np.concatenate((np.full(h, x[0]), np.asarray(x, dtype=float), np.full(h, x[-1])))


def _centred_mean(padded: np.ndarray, h: int) -> np.ndarray:
    """Per original sample k: the mean of padded[k .. k + 2h], the ends at half weight."""
    total = np.concatenate(([0.0], np.cumsum(padded)))
    k = np.arange(len(padded) - 2 * h) + h  # sample k in the padded series
    return (total[k + h] - total[k - h + 1] + 0.5 * (padded[k - h] + padded[k + h])) / (2 * h)


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class LineResistance:
    """The nominal model's resistance as an acceleration, -(R_b(v) + R_c(s, v)) / m(1+gamma)
    (Eq. 6-8, 30): the part of the disturbance the controller knows. The line's part is
    piecewise linear in position (`TrainTables.line_tables`), or, with `cells_s_m` (a
    profile's cells), its jumps spread over each cell, as the planners book a cell."""

    __slots__ = ("_starts", "_static", "_slope", "_quad", "_r0", "_r1", "_r2")

    def __init__(self, envelope: TrainTables, cells_s_m: list[float] | None = None) -> None:
        inv_m = -1.0 / envelope.effective_mass_kg
        starts, static_per_kg, quad = envelope.line_tables()
        self._starts = list(starts)
        self._static = [x * envelope.mass_kg * inv_m for x in static_per_kg]
        self._slope = [x * envelope.mass_kg * inv_m for x in envelope.line_slopes()]
        self._quad = [x * inv_m for x in quad]
        self._r0 = envelope.r0_n * inv_m
        self._r1 = envelope.r1_n_per_mps * inv_m
        self._r2 = envelope.r2_n_per_mps2 * inv_m
        if cells_s_m is not None:
            jumps = envelope.line_jumps()[1]
            self._book(cells_s_m, [0.0] + [x * envelope.mass_kg * inv_m for x in jumps])

    def at(self, s_m: float, v_mps: float) -> float:
        k = bisect_right(self._starts, s_m) - 1
        k = k if k > 0 else 0
        v = v_mps
        static = self._static[k] + self._slope[k] * (s_m - self._starts[k])
        return static + self._r0 + (self._r1 + (self._r2 + self._quad[k]) * v) * v

    def path_means(self, s_m: float, ahead_m: float, v_mps: float) -> tuple[float, float]:
        """The resistance at speed `v_mps` over the path [s, s + ahead]: its mean, and its
        mean weighted by the path left, 2 (ahead - x) / ahead^2 at x from s. At a constant
        speed these are what it does over the prediction horizon to the speed and to the
        position (the predictor's d and d_position); exact for this piecewise-linear table,
        so the prediction moves continuously as a gradient change comes into its horizon."""
        if not ahead_m > 1e-9:
            here = self.at(s_m, v_mps)
            return here, here
        starts = self._starts
        last = len(starts) - 1
        k = bisect_right(starts, s_m) - 1
        k = k if k > 0 else 0
        speed_base = self._r0 + (self._r1 + self._r2 * v_mps) * v_mps
        v2 = v_mps * v_mps
        inv_ahead = 1.0 / ahead_m
        # In u = x / ahead (no powers that overflow for an absurd speed): the mean is
        # int f du and the weighted mean 2 int (1 - u) f du, over u in [0, 1].
        total = moment = 0.0
        u0 = 0.0
        while u0 < 1.0:
            u1 = 1.0 if k >= last else min(1.0, (starts[k + 1] - s_m) * inv_ahead)
            if u1 > u0:
                # f(u) = alpha + slope u on this piece
                slope = self._slope[k] * ahead_m
                alpha = (self._static[k] + self._slope[k] * (s_m - starts[k]) + speed_base
                         + self._quad[k] * v2)
                d1 = u1 - u0
                d2 = (u1 * u1 - u0 * u0) * 0.5
                d3 = (u1 * u1 * u1 - u0 * u0 * u0) / 3.0
                total += alpha * d1 + slope * d2
                moment += alpha * (d1 - d2) + slope * (d2 - d3)
            u0 = u1
            k += 1
        return total, 2.0 * moment

    def speed_part(self, s_m: float, v_mps: float) -> float:
        """at(s, v) - at(s, 0): the part of the resistance that grows with the speed."""
        k = bisect_right(self._starts, s_m) - 1
        k = k if k > 0 else 0
        return (self._r1 + (self._r2 + self._quad[k]) * v_mps) * v_mps

    def _book(self, cells_s_m: list[float], jumps: list[float]) -> None:
        """The line's jumps (where a gradient section, curve or tunnel ends) averaged over
        each cell between `cells_s_m` (a cell of no length is skipped), as a planner's cell
        spreads them; its continuous change (inside a vertical curve) as it is, which the
        force can follow. Before the first and after the last cell, the first and last
        cell's mean of the jumps. `jumps`: the static part's jump at each piece's start (0
        at the first), as this table reads it (`TrainTables.line_jumps`)."""
        edges = np.unique(np.asarray(cells_s_m, dtype=float))
        if len(edges) < 2:
            return
        starts = np.asarray(self._starts)
        static, slope, quad = (np.asarray(x) for x in (self._static, self._slope, self._quad))
        # H(s), the sum of the jumps up to s, on each piece; the rest, static - H, is
        # continuous.
        level = np.cumsum(np.asarray(jumps, dtype=float))
        width = np.diff(edges)
        # Cell means of H and of the v^2 coefficient (both piecewise constant).
        ends = np.append(starts[1:], max(float(edges[-1]), float(starts[-1])) + 1.0)
        h0 = np.concatenate(([0.0], np.cumsum(level * (ends - starts))))
        q0 = np.concatenate(([0.0], np.cumsum(quad * (ends - starts))))

        def integral(x: np.ndarray, base: np.ndarray, value: np.ndarray) -> np.ndarray:
            k = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, len(starts) - 1)
            return base[k] + value[k] * (x - starts[k])

        h_mean = np.diff(integral(edges, h0, level)) / width
        q_mean = np.diff(integral(edges, q0, quad)) / width
        # Pieces of both partitions: the continuous part keeps its piece's slope.
        cuts = np.union1d(starts, edges[:-1])
        piece = np.clip(np.searchsorted(starts, cuts, side="right") - 1, 0, len(starts) - 1)
        cell = np.clip(np.searchsorted(edges, cuts, side="right") - 1, 0, len(width) - 1)
        continuous = static[piece] + slope[piece] * (cuts - starts[piece]) - level[piece]
        self._starts = cuts.tolist()
        self._static = (continuous + h_mean[cell]).tolist()
        self._slope = slope[piece].tolist()
        self._quad = q_mean[cell].tolist()


_new = tuple.__new__  # Command(...) without the slow NamedTuple constructor
