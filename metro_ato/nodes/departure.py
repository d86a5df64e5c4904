"""The plant's departure gate: the train moves only once every named reader hears it.

The launcher's view of the graph does not prove that a writer already sends to a reader of
another process: the match is made between the writer and each reader, on each side. So the
plant waits until
- its writers of `train/state` and `/clock` have matched the readers of the nodes named in
  `departure_readers` (the controller, the recorder), and its reader of `train/command` has
  matched the controller's writer;
- the controller reports on `control/status` that its `train/command` writer and its
  `train/state` reader are matched with the plant (and the recorder), and that it answers
  train/state (`tracking`: the digest of the plant's profile, which the plant keeps with the
  profile, `TripSequence.profile_digest`; in a line service `SERVICE_TRACKING`, once it has
  the line): else the first states would go unanswered;
- the recorder reports on `recorder/status` that its readers have matched the writers of the
  plant's and the controller's streams (`writer_watch`);
after `match_timeout_s` the train goes anyway and `late` says who will miss the start.
"""
from __future__ import annotations

import time
from typing import Callable

from rclpy.node import Node

from metro_ato.nodes.contract import load_contract
from metro_ato.nodes.messages import json_from_msg
from metro_ato.nodes.pacing import LOOK_EVERY_S, Poller
from metro_ato.nodes.qos import node_names, subscription, unmatched_peers
from metro_ato.nodes.writer_watch import watched_streams

CONTROLLER, RECORDER = "tracking_controller", "recorder"
SERVICE_TRACKING = "line service"   # control/status `tracking` of a service's controller


class DepartureGate:
    """`ready()` is True once both sides of every match are made or the wait timed out."""

    def __init__(self, node: Node, writers: dict, command_reader, departure_readers: str,
                 match_timeout_s: float, guard, run_id: str, on_change: Callable[[], None]) -> None:
        """`writers`: {topic: the node's publisher of it} for train/state and /clock;
        `command_reader`: the node's subscription of train/command; `on_change` is called when
        a status report arrives."""
        wanted = set(node_names(departure_readers))
        contract = load_contract()
        self._node, self._guard, self._run_id, self._on_change = node, guard, run_id, on_change
        self._readers = [(pub, sorted(wanted & set(contract[topic].subscribers)))
                         for topic, pub in writers.items()]
        self.wait_for_controller = CONTROLLER in wanted
        self._command_reader = command_reader
        self.controller_matched = False
        self.controller_tracking: str | None = None   # what the controller reports it tracks
        publishers = {node.get_name()} | ({CONTROLLER} if self.wait_for_controller else set())
        self._recorded = (sorted(t for t, writer in watched_streams(contract).items()
                                 if writer in publishers) if RECORDER in wanted else [])
        self.recorder_matched: set[str] = set()
        self._timeout_s = match_timeout_s
        self._since: float | None = None
        self._poller: Poller | None = None   # while waiting: looks again
        self.late: str | None = None   # who missed the start, once the gate opened without them
        self.inputs = [subscription(node, "control/status", self._on_control_status),
                       subscription(node, "recorder/status", self._on_recorder_status)]

    def _on_control_status(self, msg) -> None:
        status = self._guard.decode(json_from_msg, "control/status", msg, self._run_id)
        if status is not None:
            self.controller_matched = bool(status.get("command_readers_matched", False))
            self.controller_tracking = status.get("tracking")
            self._on_change()

    def _on_recorder_status(self, msg) -> None:
        status = self._guard.decode(json_from_msg, "recorder/status", msg, self._run_id)
        if status is not None:
            self.recorder_matched = set(status.get("writers_matched", ()))
            self._on_change()

    def missing(self, tracking: str | None = None) -> list[str]:
        """'topic: node' of each match not made yet, on the plant's side and as the controller
        and the recorder report theirs; given `tracking` (the plant's profile digest, or
        SERVICE_TRACKING), also while the controller does not report tracking that."""
        missing = []
        for pub, nodes in self._readers:
            missing += unmatched_peers(self._node, pub, nodes)
        if self.wait_for_controller:
            missing += unmatched_peers(self._node, self._command_reader, [CONTROLLER])
            if not self.controller_matched:
                missing.append("/train/command: the controller has not reported its writer "
                               "and reader matched (control/status)")
            if tracking is not None and self.controller_tracking != tracking:
                plan = "/plan/sections" if tracking == SERVICE_TRACKING else "/plan/profile"
                missing.append(f"{plan}: the controller has not reported tracking the plant's "
                               "plan (control/status)")
        missing += [f"{self._node.resolve_topic_name(topic)}: the recorder has not reported "
                    "the writer matched (recorder/status)" for topic in self._recorded
                    if topic not in self.recorder_matched]
        return missing

    def ready(self, tracking: str | None = None) -> bool:
        """True when the train may depart: everyone is matched (`missing`), or the wait is
        over (then `late` names who misses the start). While False, `on_change` is called
        every `LOOK_EVERY_S` to ask again."""
        missing = self.missing(tracking)
        now = time.perf_counter()
        if self._since is None:
            self._since = now
        waited = now - self._since
        if missing and waited < self._timeout_s:
            if self._poller is None:
                self._poller = Poller(self._node, self._on_change)
            return False
        if self._poller is not None:
            self._poller.stop()
            self._poller = None
        self._since = None
        self.late = (f"departed after {waited:.1f} s without " + "; ".join(missing)
                     + ": they miss the start of the trip") if missing else None
        return True
