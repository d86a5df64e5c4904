"""Tracking controller node: one command per plant step, from the train state and the profile.

The controller (atsmc-dob | atsmc | stsmc | pid) is built when the line, the train and a
profile of this run have arrived, and rebuilt when a new profile arrives
(`control/trip_tracking.py`); it runs under the core's supervision (`control/supervision.py`:
stale input, the safe command, recovery after a watchdog or ATP brake). Each `train/state` is
answered on `train/command` with the same step; a state lost on the way (injected faults) is
answered from the last one that arrived.
`control/status` reports once the command writer has matched its readers (`command_readers`)
and, with the plant among them, the `train/state` reader the plant's writer: the plant's
departure waits for it.

A line service (`service`, `service_controller.py`): each leg is tracked on its section of
`plan/sections` (the latest revision), the train held at the station until the leg's section
is in and once it has ended; until a re-planned section of the running leg is in, the
controller tracks what it has (after an override, its recovery reference). Its events then
carry the leg and the measured state.
"""
from __future__ import annotations

import math
import sys

from rclpy.node import Node

from metro_ato.control.registry import make_controller
from metro_ato.control.supervision import CODE_HOLD, SAFE_COMMAND_MPS2, Supervisor
from metro_ato.control.trip_tracking import TripTracking
from metro_ato.model.tables import TrainTables
from metro_ato.nodes.contract import topic
from metro_ato.nodes.declare import declare_parameters
from metro_ato.nodes.departure import SERVICE_TRACKING
from metro_ato.nodes.faults import make_injector
from metro_ato.nodes.guard import InputGuard
from metro_ato.nodes.identity import check_run_id
from metro_ato.nodes.inbox import ProfileInbox, ScenarioInbox
from metro_ato.nodes.messages import RowCodec, json_msg
from metro_ato.nodes.pacing import Poller
from metro_ato.nodes.qos import (
    node_names,
    publisher,
    raw_publish,
    subscription,
    unmatched_peers,
)
from metro_ato.nodes.runtime import run_node
from metro_ato.nodes.service_controller import ServiceTracking

NAME = "tracking_controller"
_S_MEASURED, _V_MEASURED, _EMERGENCY = (topic("train/state").fields.index(f) for f in (
    "s_measured_m", "v_measured_mps", "emergency"))


class TrackingControllerNode(Node):
    """The controller of one train; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        s = self.settings = declare_parameters(self, NAME)
        self.run_id = check_run_id(s["run_id"])
        self.name_, self.dt_s = s["controller"], s["dt_s"]
        make_controller(self.name_, s["delay_s"], s["lag_s"], self.dt_s)  # fail fast
        self._stale_steps = int(round(s["state_timeout_s"] / self.dt_s))
        self._state_faults = make_injector(self, "fault_state_", self.dt_s)
        self.guard = InputGuard(self, lambda kind, message: self._event(kind, 0, 0.0, message))
        self.trip_tracking = TripTracking(self.name_, s["delay_s"], s["lag_s"], self.dt_s,
                                          self._stale_steps)
        self._tracking: str | None = None   # what it answers train/state with (control/status)
        self.events: list[dict] = []
        self.answered = 0
        # Measurements may be NaN (a failed sensor): the supervised controller brakes.
        self._state_codec = RowCodec("train/state", ("s_measured_m", "v_measured_mps"),
                                     run_id=self.run_id)
        self._command_codec = RowCodec("train/command", run_id=self.run_id)
        self._pubs = {t: publisher(self, t) for t in ("train/command", "control/events",
                                                       "control/status")}
        self._publish_command = raw_publish(self._pubs["train/command"])
        self.scenario_inbox = ScenarioInbox(self, self._on_scenario, self.guard, self.run_id)
        self.profile_inbox = ProfileInbox(self, self._on_profile, self.guard, self.run_id)
        self.service = bool(s["service"])
        self._event_extra: dict = {}
        # its input is subscribed in every graph (the contract's), used in a line service
        self.legs = ServiceTracking(self, s, self._stale_steps, self._event)
        self._state_input = subscription(self, "train/state", self._on_state, raw=True)
        self._command_readers = node_names(s["command_readers"])
        self._readers_matched = not self._command_readers
        self._status = ("", "")   # (state, message) last published: none yet
        self._readers_poller = None if self._readers_matched else Poller(self,
                                                                          self._check_readers)
        self._publish_status("waiting", "waiting for line data and a profile")

    def _check_readers(self) -> bool:
        plant = ["train_plant"] if "train_plant" in self._command_readers else []
        if (unmatched_peers(self, self._pubs["train/command"], self._command_readers)
                or unmatched_peers(self, self._state_input, plant)):
            return False
        self._readers_matched = True
        self._publish_status(*self._status)
        return True

    def _on_scenario(self, vehicle, line) -> None:
        tables = TrainTables(vehicle, line)
        self.trip_tracking.set_line(vehicle, line, tables)
        if self.service:
            self.legs.set_line(vehicle, line, tables)
            self._tracking = SERVICE_TRACKING
            self._publish_status("ready", "a line service: tracking plan/sections leg by leg")
        self._build()

    def _on_profile(self, profile) -> None:
        self.trip_tracking.profile = profile
        self._build()

    def _build(self) -> None:
        status = self.trip_tracking.build()
        if status is None:
            return
        if status[0] == "ready":
            self._tracking = self.trip_tracking.tracking
        self._publish_events(self.trip_tracking)
        self._publish_status(*status)

    def _on_state(self, data: bytes) -> None:
        if not (self.legs.lines if self.service else self.trip_tracking.supervisor is not None):
            return
        row = self.guard.decode(self._state_codec.decode_cdr, data)
        if row is None:
            return
        step, t, s_m, v_mps = int(row[0]), row[1], row[_S_MEASURED], row[_V_MEASURED]
        if self.service:
            self._event_extra = {"leg": self.legs.leg, "s_m": s_m, "v_mps": v_mps}
            supervisor = self.legs.supervisor_at(step, t, s_m, v_mps)
            self._event_extra["leg"] = self.legs.leg
        else:
            supervisor = self.trip_tracking.supervisor_at(step)
        if supervisor is None:   # a service's leg without a section yet: hold the train
            self._publish_command(self._command_codec.encode_cdr((
                step, t, SAFE_COMMAND_MPS2, s_m, 0.0, CODE_HOLD)))
            self.answered += 1
            return
        self._answer(supervisor, row)

    def _answer(self, supervisor: Supervisor, row) -> None:
        step, t = int(row[0]), row[1]
        delivered = self._state_faults is None or not self._state_faults.lost_now()
        a_cmd = supervisor.command(step, t, row[_S_MEASURED], row[_V_MEASURED], delivered,
                                   row[_EMERGENCY] != 0.0)
        if supervisor.events:
            self._publish_events(supervisor)
        s_ref, v_ref = supervisor.reference_at(t)
        self._publish_command(self._command_codec.encode_cdr((
            step, t, a_cmd, s_ref, v_ref, supervisor.code)))
        if not self.answered:
            self.get_logger().info(f"answering train/state from step {step}")
        self.answered += 1

    def _publish_events(self, source: Supervisor | TripTracking) -> None:
        for kind, step, t, message in source.take_events():
            self._event(kind, step, t, message)

    def _publish_status(self, state: str, message: str) -> None:
        if (state, message) != self._status:
            self.get_logger().info(f"status {state}: {message}")
        self._status = (state, message)
        s = self.settings
        self._pubs["control/status"].publish(json_msg({
            "state": state, "message": message, "controller": self.name_, "dt_s": self.dt_s,
            "delay_s": s["delay_s"], "lag_s": s["lag_s"],
            "command_readers_matched": self._readers_matched,
            "tracking": self._tracking}, self.run_id))

    def _event(self, kind: str, step: int, t: float, message: str) -> None:
        event = {"event": kind, "message": message, "step": step,
                 "t_s": round(t, 6) if math.isfinite(t) else None, **self._event_extra}
        self.events.append(event)
        self.get_logger().warning(f"{kind}: {message}")
        self._pubs["control/events"].publish(json_msg(event, self.run_id))


def main(args: list[str] | None = None) -> int:
    """Entry point of the node in its own process."""
    return run_node(TrackingControllerNode, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
