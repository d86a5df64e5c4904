"""The four controllers by name (a plain dict of factories, with helpful failures), their
tuned gains, and what every controller takes from the nominal train model.

A controller is built from three layers, later ones overriding earlier ones:
1. what the train model fixes (`train_settings`, from the nominal tables: envelopes and
   mass): the command range the drive can deliver, the precision stop's deceleration range
   and the holding brake; the delay and lag are the controller's own arguments;
2. the gains of the tuning procedure (`TUNED`, metro_ato.control.tuning, docs/CONTROL.md),
   the same for every train: they were tuned on training sections of every bundled train;
3. the caller's overrides.
"""
from __future__ import annotations

from dataclasses import fields, replace
from typing import Any, Callable

from metro_ato.control.base import Controller
from metro_ato.control.dob import DisturbanceObserver, DisturbanceObserverParams
from metro_ato.control.overspeed import guard_for
from metro_ato.control.pid import PIDController, PIDParams
from metro_ato.control.smc import TerminalSlidingModeController, TerminalSlidingModeParams
from metro_ato.control.stopping import PrecisionStopParams
from metro_ato.control.supervision import Supervisor
from metro_ato.errors import ParameterError
from metro_ato.model.line import Line
from metro_ato.model.tables import TrainTables
from metro_ato.model.vehicle import Vehicle
from metro_ato.names import one_of
from metro_ato.profile import SpeedProfile

TUNED_SMC = TerminalSlidingModeParams()
TUNED_PID = PIDParams()
TUNED_DOB = DisturbanceObserverParams()
# Per-controller results of the tuning procedure (metro_ato.control.tuning, docs/CONTROL.md;
# regenerate with `python scripts/tune_controllers.py`). "preview_factor" scales the PID's
# feed-forward preview with T_d + tau. All four were tuned on the training plans of
# planning.headroom.plan_for_tracking (the training set with its steep descents), with the
# exact delay predictor and the step-mean reference acceleration (2026-12-18).
TUNED: dict[str, dict[str, Any]] = {
    "pid": {"kp_per_s": 0.6414, "ki_per_s2": 0.0086, "kd": 0.1319, "kx_per_s2": 0.1201,
            "preview_factor": 1.0044, "coast_dead_zone_mps2": 0.0357},
    "stsmc": {"beta_per_s": 0.0485, "switching_gain_mps2": 0.3104, "boundary_layer": 0.0519,
              "pq": (5, 3), "power_band_mps": 0.1596, "coast_dead_zone_mps2": 0.3956},
    "atsmc": {"beta_per_s": 0.1221, "switching_gain_mps2": 0.3714, "boundary_layer": 0.2893,
              "pq": (9, 7), "power_band_mps": 0.1795, "coast_dead_zone_mps2": 0.2428,
              "a_rate": 0.4366},
    "atsmc-dob": {"beta_per_s": 0.0537, "switching_gain_mps2": 0.2735, "boundary_layer": 0.2556,
                  "pq": (5, 3), "power_band_mps": 0.0544, "coast_dead_zone_mps2": 0.0072,
                  "a_rate": 0.0179, "dob_filter_s": 1.5, "shape_lag": True,
                  "follow_line": True},
}
STOP_SPEED_MPS = 10.0      # the precision stop's deceleration is what the train has below this
HOLD_BRAKE_SHARE = 0.5     # the holding brake at the platform: this share of that deceleration
ESTIMATE_MARGIN = 1.5      # resistance estimates may reach this many times the largest one


def largest_resistance_mps2(envelope: TrainTables) -> float:
    """The largest resistance of the nominal train on its line as an acceleration: the
    steepest gradient (with its curves) plus the Davis and tunnel drag at top speed (Eq. 6-8)."""
    _, static_per_kg, quad = envelope.line_tables()
    v = envelope.vehicle.max_speed_mps
    line = max(abs(x) for x in static_per_kg) * envelope.mass_kg
    drag = (envelope.r0_n + (envelope.r1_n_per_mps + (envelope.r2_n_per_mps2 + max(quad)) * v)
            * v)
    return (line + drag) / envelope.effective_mass_kg


def train_settings(name: str, envelope: TrainTables) -> dict[str, Any]:
    """Overrides of controller `name`'s parameters fixed by the nominal train: the command
    range [-F_b,max / m, F_t,max / m] of its envelopes at their peaks (Eq. 2, 4; the
    position-dependent net limits are the command range's, `base.CommandRange`), the
    precision stop's largest deceleration b_stop (what the braking envelope and the net limit
    give below STOP_SPEED_MPS), the holding brake (HOLD_BRAKE_SHARE of b_stop), and the
    bound of the resistance estimate (ATSMC's a_hat, the PID's integral):
    ESTIMATE_MARGIN x `largest_resistance_mps2`."""
    trac, brake, inv_step, _ = envelope.speed_tables()
    m = envelope.effective_mass_kg
    b_stop = min(brake[:max(2, int(STOP_SPEED_MPS * inv_step))]) / m
    if envelope.vehicle.max_deceleration_mps2 is not None:
        b_stop = min(b_stop, envelope.vehicle.max_deceleration_mps2)
    stop = PrecisionStopParams()
    bound = ESTIMATE_MARGIN * largest_resistance_mps2(envelope)
    out: dict[str, Any] = {
        "max_command_mps2": max(trac) / m, "min_command_mps2": -max(brake) / m,
        "hold_brake_mps2": -HOLD_BRAKE_SHARE * b_stop,
        "stop": replace(stop, max_deceleration_mps2=b_stop,
                        min_deceleration_mps2=min(stop.min_deceleration_mps2, 0.5 * b_stop))}
    if name == "pid":
        out["integral_limit_mps2"] = bound
    else:
        out["a_hat_bounds_mps2"] = (-bound, bound)
    return out


def to_overrides(name: str, sample: dict[str, Any], delay_s: float,
                 lag_s: float) -> dict[str, Any]:
    """A tuning sample (the search space's names, metro_ato.control.tuning) -> the keyword
    overrides of make_controller."""
    out = dict(sample)
    if "pq" in out:
        out["p"], out["q"] = out.pop("pq")
    if "a_rate" in out:
        out["adaptation_rates"] = (out.pop("a_rate"), 0.0, 0.0)
    if "preview_factor" in out:
        out["feedforward_preview_s"] = out.pop("preview_factor") * (delay_s + lag_s)
    return out


def _smc(adaptive: bool, dob: bool) -> Callable[..., Controller]:
    def build(delay_s: float, lag_s: float, dt_s: float = 0.01,
              envelope: TrainTables | None = None, **overrides: Any) -> Controller:
        dob_over = {k[4:]: overrides.pop(k) for k in list(overrides) if k.startswith("dob_")}
        params = replace(TUNED_SMC, delay_s=delay_s, lag_s=lag_s, dt_s=dt_s, adaptive=adaptive,
                         **_checked(TerminalSlidingModeParams, overrides))
        observer = None
        if dob:
            observer = DisturbanceObserver(replace(
                TUNED_DOB, delay_s=delay_s, lag_s=lag_s, dt_s=dt_s,
                **_checked(DisturbanceObserverParams, dob_over)))
        return TerminalSlidingModeController(params, observer, envelope=envelope)
    return build


def _pid(delay_s: float, lag_s: float, dt_s: float = 0.01, envelope: TrainTables | None = None,
         **overrides: Any) -> Controller:
    return PIDController(replace(TUNED_PID, dt_s=dt_s, delay_s=delay_s, lag_s=lag_s,
                                 **_checked(PIDParams, overrides)), envelope=envelope)


def _checked(cls: type, overrides: dict[str, Any]) -> dict[str, Any]:
    names = [f.name for f in fields(cls)]
    for key in overrides:
        if key not in names:
            raise ParameterError(key, overrides[key], f"a field of {cls.__name__}: "
                                 + ", ".join(names), "make_controller")
    return overrides


CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "atsmc-dob": _smc(adaptive=True, dob=True),
    "atsmc": _smc(adaptive=True, dob=False),
    "stsmc": _smc(adaptive=False, dob=False),
    "pid": _pid,
}


def make_controller(name: str, delay_s: float, lag_s: float, dt_s: float = 0.01,
                    envelope: TrainTables | None = None, **overrides: Any) -> Controller:
    """A controller for a plant with nominal delay T_d = `delay_s` and lag tau = `lag_s`;
    `envelope` (the nominal train's tables) bounds its commands by the drive's limits and
    fixes what `train_settings` derives from it."""
    if name not in CONTROLLERS:
        raise ParameterError("controller", name, one_of(name, CONTROLLERS))
    merged = train_settings(name, envelope) if envelope is not None else {}
    merged.update(to_overrides(name, TUNED[name], delay_s, lag_s))
    merged.update(overrides)
    return CONTROLLERS[name](delay_s, lag_s, dt_s, envelope, **merged)


def make_supervised(name: str, delay_s: float, lag_s: float, dt_s: float, tables: TrainTables,
                    profile: SpeedProfile, vehicle: Vehicle, line: Line,
                    stale_steps: int) -> Supervisor:
    """`make_controller` on the train's tables under the core's supervision of `profile`
    (stale input after `stale_steps` steps, the safe command, recovery, the overspeed
    guard)."""
    controller = make_controller(name, delay_s, lag_s, dt_s, envelope=tables)
    return Supervisor(controller, profile, vehicle, line, dt_s, stale_steps,
                      guard_for(vehicle, line, delay_s, lag_s, dt_s))
