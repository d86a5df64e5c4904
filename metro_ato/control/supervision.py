"""The ATO around a controller: stale input, the safe command, recovery after an override.

Used by the core closed loop and by the controller node, step by step:
- a measurement lost on the way is answered with the last one that arrived; once that is older
  than `stale_steps`, the controller's own safe command (a non-finite measurement: full
  service brake, code STALE_STATE);
- a profile that does not belong to the line data is not tracked: the safe command
  (code STALE_REFERENCE) until a good one arrives;
- after the train was out of the controller's hands (a watchdog or ATP brake, a stale
  measurement, a controller that started mid-trip) the controller restarts (its observer and
  adaptation learnt from commands that never acted) and, when the train is more than
  RECOVER_MIN_GAP_M or RECOVER_MIN_DV_MPS off its reference, tracks a recovery reference from
  where the train is (`recovery.py`) instead of chasing the lost time above the plan;
- with a `guard` (`overspeed.py`), every command is capped so that the train stays under the
  safety limit whatever the controller asks (code GUARDED; the controller is told the
  command sent, `Controller.issued`).
"""
from __future__ import annotations

import math
from mypy_extensions import mypyc_attr

from metro_ato.control.base import (
    STATUS_HOLD,
    STATUS_INVALID_INPUT,
    STATUS_OK,
    STATUS_SATURATED,
    Controller,
    ReferenceTable,
)
from metro_ato.control.overspeed import OverspeedGuard
from metro_ato.control.recovery import recovery_profile
from metro_ato.errors import MetroAtoError, require
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.profile import SpeedProfile

CODE_OK, CODE_SATURATED, CODE_INVALID_INPUT, CODE_HOLD = 0, 1, 2, 3
CODE_STALE_STATE = 4      # the measurement is older than the state timeout: safe brake
CODE_STALE_REFERENCE = 5  # the profile does not belong to the line data: safe brake
CODE_GUARDED = 6          # the overspeed guard lowered the controller's command
STATUS_CODES = {STATUS_OK: CODE_OK, STATUS_SATURATED: CODE_SATURATED,
                STATUS_INVALID_INPUT: CODE_INVALID_INPUT, STATUS_HOLD: CODE_HOLD}
RECOVER_MIN_GAP_M = 2.0     # recover when this far off the reference ...
RECOVER_MIN_DV_MPS = 1.0    # ... or this much off its speed
SAFE_COMMAND_MPS2 = -1e9    # what a non-finite command is sent as (the plant brakes fully)
GUARD_EVENT_GAP_S = 1.0     # a guard event when the guard acts again after this long


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class Supervisor:
    """Supervises `controller` tracking `profile` of `line` with `vehicle`, at step `dt_s`,
    its commands capped by `guard` (None: not guarded)."""

    def __init__(self, controller: Controller, profile: SpeedProfile, vehicle: Vehicle,
                 line: Line, dt_s: float, stale_steps: int,
                 guard: OverspeedGuard | None = None) -> None:
        require(stale_steps >= 0, "stale_steps", stale_steps, "a number of steps >= 0",
                "Supervisor")
        self.controller = controller
        self.profile = profile
        self.vehicle, self.line = vehicle, line
        self.dt_s = dt_s
        self.stale_steps = stale_steps
        self.reference = ReferenceTable.from_profile(profile, dt_s)
        self.reference_ok = True
        self.time_offset_s = 0.0     # reference time = train time - offset (recovery)
        self.recovery_pending = True  # a controller that starts mid-trip joins the train
        self.stale = False
        self.has_measurement = False
        self.measured_step, self.s_measured_m, self.v_measured_mps = 0, math.nan, math.nan
        self.code = CODE_OK           # the status code of the last command
        self.events: list[tuple[str, int, float, str]] = []
        self.guard = guard
        self.guarded_steps = 0        # commands the guard lowered
        self._guarded_step = -(2**62)
        controller.reset()
        if guard is not None:
            guard.reset()

    def hold_reference(self, reason: str) -> None:
        """Track nothing (the safe command) until `track` gets a profile of this line."""
        if self.reference_ok:
            self.reference_ok = False
            self.events.append(("profile-rejected", 0, 0.0, reason))

    def new_trip(self) -> None:
        """The plant started the next trip: the original profile, from its start."""
        self.reference = ReferenceTable.from_profile(self.profile, self.dt_s)
        self.controller.reset()
        if self.guard is not None:
            self.guard.reset()
        self.time_offset_s = 0.0
        self.has_measurement = self.stale = self.recovery_pending = False

    def command(self, step: int, t_s: float, s_m: float, v_mps: float, delivered: bool,
                emergency: bool) -> float:
        """The command [m/s^2] answering the state of `step` at `t_s` (its status code is
        then `code`): (s_m, v_mps) measured, unless the measurement was lost on the way
        (`delivered` False); `emergency` when the plant's watchdog or ATP overrides the ATO."""
        age = 0
        if delivered:
            self.has_measurement = True
            self.measured_step, self.s_measured_m, self.v_measured_mps = step, s_m, v_mps
        elif self.has_measurement:
            age = step - self.measured_step
            s_m, v_mps = self.s_measured_m, self.v_measured_mps
        else:
            s_m, v_mps = math.nan, math.nan
        stale = age > self.stale_steps
        if stale != self.stale:
            self.stale = stale
            self.events.append(("stale-state", step, t_s, f"measurement {age} steps old: safe "
                                "brake") if stale else
                               ("state-fresh", step, t_s, "fresh measurements again"))
        if stale or emergency:
            self.recovery_pending = True
        elif self.recovery_pending:
            self.recovery_pending = False
            if t_s > 0.0:
                self.controller.reset()
                s_ref, v_ref, _ = self.reference.at(t_s - self.time_offset_s)
                if abs(s_ref - s_m) > RECOVER_MIN_GAP_M or abs(v_ref - v_mps) > RECOVER_MIN_DV_MPS:
                    self._recover(step, t_s, s_m, v_mps)
        t_ref = t_s - self.time_offset_s
        if stale or not self.reference_ok:
            a_cmd, _ = self.controller.step(t_ref, math.nan, math.nan, self.reference)
            self.code = CODE_STALE_STATE if stale else CODE_STALE_REFERENCE
        else:
            a_cmd, status = self.controller.step(t_ref, s_m, v_mps, self.reference)
            self.code = CODE_OK if status is STATUS_OK else STATUS_CODES.get(
                status, CODE_INVALID_INPUT)
        if not math.isfinite(a_cmd):
            a_cmd = SAFE_COMMAND_MPS2
        guard = self.guard
        if guard is not None:
            known = math.isfinite(s_m) and math.isfinite(v_mps)
            if known and not stale:
                capped = guard.cap(s_m, v_mps, a_cmd)
                if capped < a_cmd:
                    self._guarded(step, t_s, s_m, v_mps, a_cmd, capped)
                    a_cmd = capped
            guard.issue(s_m if known else 0.0, v_mps if known else 0.0, a_cmd)
        return a_cmd

    def _guarded(self, step: int, t_s: float, s_m: float, v_mps: float, asked: float,
                 capped: float) -> None:
        """The guard lowered the command: the code, the controller told, an event when it
        had not acted for GUARD_EVENT_GAP_S."""
        self.controller.issued(capped)
        self.code = CODE_GUARDED
        self.guarded_steps += 1
        if (step - self._guarded_step) * self.dt_s > GUARD_EVENT_GAP_S:
            self.events.append(("overspeed-guard", step, t_s, (
                f"train at {s_m:.1f} m, {v_mps:.2f} m/s: command {asked:.3f} m/s^2 capped at "
                f"{capped:.3f} m/s^2 to stay under the safety limit")))
        self._guarded_step = step

    def reference_at(self, t_s: float) -> tuple[float, float]:
        """(s_ref, v_ref) the controller tracks at train time `t_s`."""
        s_ref, v_ref, _ = self.reference.at(t_s - self.time_offset_s)
        return s_ref, v_ref

    def take_events(self) -> list[tuple[str, int, float, str]]:
        """The (kind, step, t_s, message) events since the last call."""
        events, self.events = self.events, []
        return events

    def _recover(self, step: int, t_s: float, s_m: float, v_mps: float) -> None:
        """Track a recovery reference from the train's state, starting now."""
        try:
            recovery = recovery_profile(self.profile, self.vehicle, self.line, s_m, v_mps)
        except MetroAtoError as exc:  # an implausible measurement: keep the plan
            self.events.append(("recovery-refused", step, t_s, str(exc)))
            return
        self.reference = ReferenceTable.from_profile(recovery, self.dt_s)
        self.time_offset_s = t_s
        self.events.append(("reference-recovered", step, t_s, (
            f"train at {s_m:.1f} m, {v_mps:.2f} m/s: recovery reference to the stop, "
            f"{recovery.running_time_s:.1f} s")))
