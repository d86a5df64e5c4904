"""Tracking controller node: one command per plant step, from the train state and the profile.

Parameters (msg_config/tracking_controller.yaml): controller (atsmc-dob | atsmc | stsmc |
pid), dt_s, delay_s and lag_s (the nominal actuator the controller compensates). The
controller is built when the line, the train and a profile have arrived, and rebuilt when a new
profile arrives; `train/state` messages are answered on `train/command` with the same step.

Stale inputs: a state lost on the way (injected faults, `faults.py`) is answered with the last
measurement that arrived; once that is older than `state_timeout_s` the controller sends its
safe command (full service brake, status 4) until a fresh one arrives, and says so on
`control/events`. When the train was out of this controller's hands (a watchdog or ATP brake,
a stale measurement, a controller that (re)started mid-trip) and is more than 2 m or 1 m/s off
its reference, the controller resets and tracks a recovery reference from where the train is
(`metro_ato/control/recovery.py`: the plan over distance, capped by an acceleration at 80 % of
the traction envelope from the train's state) instead of chasing the lost time above the plan; the recorded KPIs still
measure the original timetable.
"""
from __future__ import annotations

import math
import sys

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from metro_ato.control.base import (
    STATUS_HOLD,
    STATUS_INVALID_INPUT,
    STATUS_OK,
    STATUS_SATURATED,
    ReferenceTable,
)
from metro_ato.control.recovery import recovery_profile
from metro_ato.control.registry import CONTROLLERS, make_controller
from metro_ato.errors import MetroAtoError
from metro_ato.nodes.inbox import ProfileInbox, ScenarioInbox
from metro_ato.nodes.consistency import profile_mismatch
from metro_ato.nodes.faults import declare_fault_parameters, make_injector
from metro_ato.nodes.messages import MessageError, RowCodec, json_msg
from metro_ato.nodes.qos import node_names, publisher, subscription, unmatched_readers
from metro_ato.nodes.runtime import run_node
from metro_ato.model.tables import TrainTables

NAME = "tracking_controller"
STATUS_CODES = {STATUS_OK: 0, STATUS_SATURATED: 1, STATUS_INVALID_INPUT: 2, STATUS_HOLD: 3}
STATUS_STALE_STATE = 4      # the measurement is older than state_timeout_s: safe brake
STATUS_STALE_REFERENCE = 5  # the profile does not belong to the line data: safe brake
RECOVER_MIN_GAP_M = 2.0     # recover when this far off (nominal runs lag <= 0.94 m) ...
RECOVER_MIN_DV_MPS = 1.0    # ... or this much off the reference speed


class TrackingControllerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        self.declare_parameter("controller", "atsmc-dob", ParameterDescriptor(
            description="tracking controller: " + ", ".join(CONTROLLERS), read_only=True))

        def seconds(description, low, high):
            return ParameterDescriptor(description=description, read_only=True,
                                       floating_point_range=[FloatingPointRange(
                                           from_value=low, to_value=high)])
        self.declare_parameter("dt_s", 0.01, seconds("control step [s]", 0.001, 1.0))
        self.declare_parameter("delay_s", 0.8, seconds("nominal transport delay T_d [s]", 0, 10))
        self.declare_parameter("lag_s", 0.2, seconds("nominal actuator lag tau [s]", 0.0, 10.0))
        self.declare_parameter("state_timeout_s", 0.3, seconds(
            "the safe command once the latest measurement is older than this [s]", 0.0, 10.0))
        self.declare_parameter("command_readers", "", ParameterDescriptor(
            description="comma-separated nodes whose readers of train/command must be matched "
            "before control/status reports command_readers_matched (the plant departs on it; "
            "the launcher names the plant and the recorder)", read_only=True))
        declare_fault_parameters(self, "fault_state_", "train/state")
        self.name_ = self.get_parameter("controller").value
        self.dt_s = float(self.get_parameter("dt_s").value)
        self.delay_s = float(self.get_parameter("delay_s").value)
        self.lag_s = float(self.get_parameter("lag_s").value)
        make_controller(self.name_, self.delay_s, self.lag_s, self.dt_s)  # fail fast on bad input
        self._stale_steps = int(round(self.get_parameter("state_timeout_s").value / self.dt_s))
        self._state_faults = make_injector(self, "fault_state_", self.dt_s)
        self._measured: tuple[int, float, float] | None = None  # (step, s, v) last delivered
        self._stale = False
        self._time_offset_s = 0.0    # reference time = train time - offset (recovery)
        self._recovery_pending = False
        self._last_step = -(2**62)
        self.events: list[dict] = []
        self._command_pub = publisher(self, "train/command")
        self._events_pub = publisher(self, "control/events")
        self._status_pub = publisher(self, "control/status")
        # Measurements may be NaN (a failed sensor): the controller brakes and reports it.
        self._state_codec = RowCodec("train/state",
                                     allow_non_finite=("s_measured_m", "v_measured_mps"))
        self._command_codec = RowCodec("train/command")
        fields = self._state_codec.fields
        self._s_index, self._v_index = fields.index("s_measured_m"), fields.index("v_measured_mps")
        self._emergency_index = fields.index("emergency")
        self.controller = None
        self.reference: ReferenceTable | None = None
        self._profile = self._line = self._vehicle = None
        self._reference_ok = False
        self._tables: TrainTables | None = None
        self.answered = 0
        self.rejected = 0
        self._scenario = ScenarioInbox(self, self._on_scenario)
        self._profiles = ProfileInbox(self, self._on_profile)
        self._state_sub = subscription(self, "train/state", self._on_state, raw=True)
        self._command_readers = node_names(str(self.get_parameter("command_readers").value))
        self._readers_matched = not self._command_readers
        self._status = ("waiting", "waiting for line data and a profile")
        self._readers_timer = None
        if not self._readers_matched:  # look every 20 ms until the writer reaches them all
            self._readers_timer = self.create_timer(
                0.02, self._check_readers, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._publish_status(*self._status)

    def _check_readers(self) -> None:
        if unmatched_readers(self, self._command_pub, self._command_readers):
            return
        self._readers_matched = True
        self.destroy_timer(self._readers_timer)
        self._readers_timer = None
        self._publish_status(*self._status)

    def _on_scenario(self, vehicle, line) -> None:
        self._tables, self._vehicle, self._line = TrainTables(vehicle, line), vehicle, line
        self._build()

    def _on_profile(self, profile) -> None:
        self._profile = profile
        self.reference = ReferenceTable.from_profile(profile, self.dt_s)
        self._build()

    def _build(self) -> None:
        if self._tables is None or self.reference is None:
            return
        mismatch = profile_mismatch(self._profile, self._line)
        if mismatch is not None:  # a stale or foreign reference: nothing is tracked on it
            self._reference_ok = False
            self._event("profile-rejected", 0, 0.0, mismatch)
            self._publish_status("waiting" if self.controller is None else "holding",
                                 f"profile rejected: {mismatch}")
            return
        self._reference_ok = True
        self.controller = make_controller(self.name_, self.delay_s, self.lag_s, self.dt_s,
                                          envelope=self._tables)
        self.controller.reset()
        self._time_offset_s, self._measured = 0.0, None
        self._recovery_pending = True  # a controller built mid-trip joins where the train is
        self._publish_status("ready", f"tracking a {self.reference.end_time_s:.1f} s profile")

    def _publish_status(self, state: str, message: str) -> None:
        self._status = (state, message)
        self._status_pub.publish(json_msg({
            "state": state, "message": message, "controller": self.name_, "dt_s": self.dt_s,
            "delay_s": self.delay_s, "lag_s": self.lag_s,
            "command_readers_matched": self._readers_matched}))

    def _on_state(self, data: bytes) -> None:
        if self.controller is None:
            return
        try:
            row = self._state_codec.decode_cdr(data)
        except MessageError as exc:
            self.rejected += 1
            self.get_logger().error(f"ignored: {exc}")
            return
        step, t = int(row[0]), row[1]
        if step < self._last_step:  # the plant started another trip
            self._new_trip()
        self._last_step = step
        if self._state_faults is None or not self._state_faults.lost_now():
            self._measured = (step, row[self._s_index], row[self._v_index])
        measured_step, s_m, v_mps = self._measured or (step, math.nan, math.nan)
        stale = step - measured_step > self._stale_steps
        if stale != self._stale:
            self._stale = stale
            self._event("stale-state" if stale else "state-fresh", step, t,
                        f"measurement {step - measured_step} steps old: safe brake" if stale
                        else "fresh measurements again")
        # Recover after the train was out of this controller's hands: it joined mid-trip, or
        # the plant's watchdog/ATP braked (train/state `emergency`), or its measurement was stale.
        if stale or row[self._emergency_index] != 0.0:
            self._recovery_pending = True
        elif self._recovery_pending:
            self._recovery_pending = False
            if t > 0.0:
                # Its commands were overridden: the observer and the adaptation learnt from a
                # response to commands that never acted, so it starts afresh from here.
                self.controller.reset()
                s_ref, v_ref, _ = self.reference.at(t - self._time_offset_s)
                if abs(s_ref - s_m) > RECOVER_MIN_GAP_M or abs(v_ref - v_mps) > RECOVER_MIN_DV_MPS:
                    self._recover(step, t, s_m, v_mps)
        t_ref = t - self._time_offset_s
        if stale or not self._reference_ok:  # the controller's own safe command
            command = self.controller.step(t_ref, math.nan, math.nan, self.reference)
            code = STATUS_STALE_STATE if stale else STATUS_STALE_REFERENCE
        else:
            command = self.controller.step(t_ref, s_m, v_mps, self.reference)
            code = STATUS_CODES.get(command.status, 2)
        s_ref, v_ref, _ = self.reference.at(t_ref)
        a_cmd = command.a_cmd_mps2 if math.isfinite(command.a_cmd_mps2) else -1e9
        self._command_pub.publish(self._command_codec.encode_cdr((
            step, t, a_cmd, s_ref, v_ref, code)))
        self.answered += 1


    def _new_trip(self) -> None:
        self.reference = ReferenceTable.from_profile(self._profile, self.dt_s)  # not a recovery
        self.controller.reset()
        self._time_offset_s, self._measured, self._stale = 0.0, None, False
        self._recovery_pending = False

    def _recover(self, step: int, t: float, s_m: float, v_mps: float) -> None:
        """Track a recovery reference from the train's state, starting now."""
        try:
            recovery = recovery_profile(self._profile, self._vehicle, self._line, s_m, v_mps)
        except MetroAtoError as exc:  # an implausible measurement: keep the plan
            self._event("recovery-refused", step, t, str(exc))
            return
        self.reference = ReferenceTable.from_profile(recovery, self.dt_s)
        self._time_offset_s = t
        self._event("reference-recovered", step, t,
                    f"train at {s_m:.1f} m, {v_mps:.2f} m/s: recovery reference to the stop, "
                    f"{recovery.running_time_s:.1f} s")

    def _event(self, kind: str, step: int, t: float, message: str) -> None:
        event = {"event": kind, "message": message, "step": step, "t_s": round(t, 6)}
        self.events.append(event)
        self.get_logger().warning(f"{kind}: {message}")
        self._events_pub.publish(json_msg(event))


def main(args: list[str] | None = None) -> int:
    return run_node(TrackingControllerNode, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
