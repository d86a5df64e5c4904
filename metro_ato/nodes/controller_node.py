"""Tracking controller node: one command per plant step, from the train state and the profile.

Parameters (msg_config/tracking_controller.yaml): controller (atsmc-dob | atsmc | stsmc |
pid), dt_s, delay_s and lag_s (the nominal actuator the controller compensates). The
controller is built when the line, the train and a profile have arrived, and rebuilt when a new
profile arrives; `train/state` messages are answered on `train/command` with the same step.
"""
from __future__ import annotations

import math
import sys

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node

from metro_ato.control.base import (
    STATUS_HOLD,
    STATUS_INVALID_INPUT,
    STATUS_OK,
    STATUS_SATURATED,
    ReferenceTable,
)
from metro_ato.control.registry import CONTROLLERS, make_controller
from metro_ato.errors import MetroAtoError
from metro_ato.nodes.inbox import ProfileInbox, ScenarioInbox
from metro_ato.nodes.messages import MessageError, RowCodec, json_msg
from metro_ato.nodes.qos import publisher, subscription
from metro_ato.nodes.runtime import run_node
from metro_ato.plant.tables import TrainTables

NAME = "tracking_controller"
STATUS_CODES = {STATUS_OK: 0, STATUS_SATURATED: 1, STATUS_INVALID_INPUT: 2, STATUS_HOLD: 3}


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
        self.name_ = self.get_parameter("controller").value
        self.dt_s = float(self.get_parameter("dt_s").value)
        self.delay_s = float(self.get_parameter("delay_s").value)
        self.lag_s = float(self.get_parameter("lag_s").value)
        make_controller(self.name_, self.delay_s, self.lag_s, self.dt_s)  # fail fast on bad input
        self._command_pub = publisher(self, "train/command")
        self._status_pub = publisher(self, "control/status")
        # Measurements may be NaN (a failed sensor): the controller brakes and reports it.
        self._state_codec = RowCodec("train/state",
                                     allow_non_finite=("s_measured_m", "v_measured_mps"))
        self._command_codec = RowCodec("train/command")
        fields = self._state_codec.fields
        self._s_index, self._v_index = fields.index("s_measured_m"), fields.index("v_measured_mps")
        self.controller = None
        self.reference: ReferenceTable | None = None
        self._tables: TrainTables | None = None
        self.answered = 0
        self.rejected = 0
        self._scenario = ScenarioInbox(self, self._on_scenario)
        self._profiles = ProfileInbox(self, self._on_profile)
        self._state_sub = subscription(self, "train/state", self._on_state, raw=True)
        self._publish_status("waiting", "waiting for line data and a profile")

    def _on_scenario(self, vehicle, line) -> None:
        self._tables = TrainTables(vehicle, line)
        self._build()

    def _on_profile(self, profile) -> None:
        self.reference = ReferenceTable.from_profile(profile, self.dt_s)
        self._build()

    def _build(self) -> None:
        if self._tables is None or self.reference is None:
            return
        self.controller = make_controller(self.name_, self.delay_s, self.lag_s, self.dt_s,
                                          envelope=self._tables)
        self.controller.reset()
        self._publish_status("ready", f"tracking a {self.reference.end_time_s:.1f} s profile")

    def _publish_status(self, state: str, message: str) -> None:
        self._status_pub.publish(json_msg({
            "state": state, "message": message, "controller": self.name_, "dt_s": self.dt_s,
            "delay_s": self.delay_s, "lag_s": self.lag_s}))

    def _on_state(self, data: bytes) -> None:
        if self.controller is None:
            return
        try:
            row = self._state_codec.decode_cdr(data)
        except MessageError as exc:
            self.rejected += 1
            self.get_logger().error(f"ignored: {exc}")
            return
        step, t = row[0], row[1]
        command = self.controller.step(t, row[self._s_index], row[self._v_index], self.reference)
        s_ref, v_ref, _ = self.reference.at(t)
        a_cmd = command.a_cmd_mps2 if math.isfinite(command.a_cmd_mps2) else -1e9
        self._command_pub.publish(self._command_codec.encode_cdr((
            step, t, a_cmd, s_ref, v_ref, STATUS_CODES.get(command.status, 2))))
        self.answered += 1


def main(args: list[str] | None = None) -> int:
    return run_node(TrackingControllerNode, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
