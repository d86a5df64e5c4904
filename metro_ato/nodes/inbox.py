"""Latched inputs shared by the planner, controller and plant nodes: the line and train
documents and the reference profile, parsed into core objects. A malformed message is logged
and ignored; the last good value stays."""
from __future__ import annotations

from typing import Callable

from rclpy.node import Node

from metro_ato.errors import MetroAtoError
from metro_ato.io.documents import line_from_text, train_from_text
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.nodes.messages import table_from_msg
from metro_ato.nodes.qos import subscription
from metro_ato.profile import PROFILE_FIELDS, SpeedProfile


class ScenarioInbox:
    """Calls `on_ready(vehicle, line)` whenever a complete, valid pair has arrived."""

    def __init__(self, node: Node, on_ready: Callable[[Vehicle, Line], None]) -> None:
        self._node, self._on_ready = node, on_ready
        self.line: Line | None = None
        self.vehicle: Vehicle | None = None
        self.rejected = 0
        self._subs = [subscription(node, "line/description", self._on_line),
                      subscription(node, "line/vehicle", self._on_vehicle)]

    def _on_line(self, msg) -> None:
        try:
            self.line = line_from_text(msg.data, "topic line/description")
        except MetroAtoError as exc:
            self._reject(exc)
            return
        self._maybe_ready()

    def _on_vehicle(self, msg) -> None:
        try:
            self.vehicle = train_from_text(msg.data, "topic line/vehicle")
        except MetroAtoError as exc:
            self._reject(exc)
            return
        self._maybe_ready()

    def _reject(self, exc: Exception) -> None:
        self.rejected += 1
        self._node.get_logger().error(f"ignored: {exc}")

    def _maybe_ready(self) -> None:
        if self.line is not None and self.vehicle is not None:
            self._on_ready(self.vehicle, self.line)


class ProfileInbox:
    """Calls `on_profile(profile)` for every valid reference profile received."""

    def __init__(self, node: Node, on_profile: Callable[[SpeedProfile], None]) -> None:
        self._node, self._on_profile = node, on_profile
        self.profile: SpeedProfile | None = None
        self.rejected = 0
        self._sub = subscription(node, "plan/profile", self._on_msg)

    def _on_msg(self, msg) -> None:
        try:
            rows = table_from_msg("plan/profile", msg)
            profile = SpeedProfile.from_arrays(dict(zip(PROFILE_FIELDS, rows.T)))
        except MetroAtoError as exc:
            self.rejected += 1
            self._node.get_logger().error(f"ignored a reference profile: {exc}")
            return
        self.profile = profile
        self._on_profile(profile)
