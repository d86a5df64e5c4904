"""Latched inputs shared by the planner, controller and plant nodes: the line and train
documents and the reference profile, parsed into core objects. A malformed message, one of
another run, or one the node cannot build on (its callback raises a MetroAtoError) is counted
and ignored (`guard.InputGuard`); the last good value stays."""
from __future__ import annotations

from typing import Callable

import numpy as np
from rclpy.node import Node

from metro_ato.errors import MessageError, MetroAtoError
from metro_ato.io.documents import line_from_text, train_from_text
from metro_ato.io.fields import MAX_LINE_LENGTH_M
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.nodes.guard import InputGuard
from metro_ato.nodes.identity import ForeignMessage, accepts, run_id_of_document
from metro_ato.nodes.messages import table_from_msg
from metro_ato.nodes.qos import subscription
from metro_ato.profile import PROFILE_FIELDS, SpeedProfile
from metro_ato.sim.modes import Mode

# Plausibility bounds of a received profile, far beyond any train: a finite but absurd value
# (t = 1e12 s, v = 1e300 m/s) would otherwise make the controller allocate a reference table
# of that length or overflow in its arithmetic.
MAX_PROFILE_DURATION_S = 100_000.0   # the planner's largest trip_time_s
PROFILE_BOUNDS = {"t_s": (-MAX_PROFILE_DURATION_S, MAX_PROFILE_DURATION_S),
                  "s_m": (-MAX_LINE_LENGTH_M, MAX_LINE_LENGTH_M),
                  "v_mps": (0.0, 300.0), "a_mps2": (-100.0, 100.0)}
MODES = tuple(int(m) for m in Mode)


def profile_from_msg(msg, run_id: str = "") -> SpeedProfile:
    """A reference profile from a `plan/profile` table of run `run_id`, checked beyond the
    layout: values within PROFILE_BOUNDS, modes among the Mode values, the SpeedProfile
    invariants."""
    rows = table_from_msg("plan/profile", msg, run_id=run_id)
    columns = dict(zip(PROFILE_FIELDS, rows.T))
    for name, (low, high) in PROFILE_BOUNDS.items():
        bad = np.flatnonzero((columns[name] < low) | (columns[name] > high))
        if bad.size:
            raise MessageError(f"plan/profile: {name} = {columns[name][bad[0]]:g} (row "
                               f"{bad[0]}) is not allowed: expected a value in [{low:g}, "
                               f"{high:g}]")
    modes = columns["mode"]
    bad = np.flatnonzero(~np.isin(modes, MODES))
    if bad.size:
        raise MessageError(f"plan/profile: mode = {modes[bad[0]]:g} (row {bad[0]}) is not "
                           f"allowed: expected one of {', '.join(map(str, MODES))}")
    span = float(columns["t_s"][-1] - columns["t_s"][0])
    if span > MAX_PROFILE_DURATION_S:
        raise MessageError(f"plan/profile: a duration of {span:g} s is not allowed: expected "
                           f"at most {MAX_PROFILE_DURATION_S:g} s")
    try:
        return SpeedProfile.from_arrays(columns)
    except MetroAtoError as exc:
        raise MessageError(f"plan/profile: {exc}") from None


def document_text(topic_name: str, text: str, run_id: str) -> str:
    """The YAML text of a document message of run `run_id` (ForeignMessage otherwise)."""
    found = run_id_of_document(text)
    if not accepts(run_id, found):
        raise ForeignMessage(topic_name, found)
    return text


class ScenarioInbox:
    """Calls `on_ready(vehicle, line)` whenever a complete, valid pair of run `run_id` has
    arrived."""

    def __init__(self, node: Node, on_ready: Callable[[Vehicle, Line], None],
                 guard: InputGuard | None = None, run_id: str = "") -> None:
        self._node, self._on_ready, self._run_id = node, on_ready, run_id
        self._guard = guard or InputGuard(node)
        self.line: Line | None = None
        self.vehicle: Vehicle | None = None
        self.rejected = 0
        self._subs = [subscription(node, "line/description", self._on_line),
                      subscription(node, "line/vehicle", self._on_vehicle)]

    def _on_line(self, msg) -> None:
        line = self._parse("line/description", msg.data, line_from_text)
        if line is not None:
            self._offer(self.vehicle, line)

    def _on_vehicle(self, msg) -> None:
        vehicle = self._parse("line/vehicle", msg.data, train_from_text)
        if vehicle is not None:
            self._offer(vehicle, self.line)

    def _parse(self, topic_name: str, text: str, parse):
        try:
            return parse(document_text(topic_name, text, self._run_id), f"topic {topic_name}")
        except ForeignMessage as exc:
            self._guard.note_foreign(exc)
        except MetroAtoError as exc:
            self._reject(exc)
        return None

    def _offer(self, vehicle: Vehicle | None, line: Line | None) -> None:
        """Keep the new pair only when the node could build on it."""
        if vehicle is not None and line is not None:
            try:
                self._on_ready(vehicle, line)
            except MetroAtoError as exc:
                self._reject(exc)
                return
        self.vehicle, self.line = vehicle, line

    def _reject(self, exc: Exception) -> None:
        self.rejected += 1
        self._node.get_logger().error(f"ignored: {exc}")


class ProfileInbox:
    """Calls `on_profile(profile)` for every valid reference profile of run `run_id`."""

    def __init__(self, node: Node, on_profile: Callable[[SpeedProfile], None],
                 guard: InputGuard | None = None, run_id: str = "") -> None:
        self._node, self._on_profile, self._run_id = node, on_profile, run_id
        self._guard = guard or InputGuard(node)
        self.profile: SpeedProfile | None = None
        self.rejected = 0
        self._sub = subscription(node, "plan/profile", self._on_msg)

    def _on_msg(self, msg) -> None:
        try:
            profile = profile_from_msg(msg, self._run_id)
            self._on_profile(profile)
        except ForeignMessage as exc:
            self._guard.note_foreign(exc)
            return
        except MetroAtoError as exc:
            self.rejected += 1
            self._node.get_logger().error(f"ignored a reference profile: {exc}")
            return
        self.profile = profile
