"""The plant's departure gate: the train moves only once every named reader hears it.

The launcher's view of the graph does not prove that a writer already sends to a reader of
another process: the match is made between the writer and each reader. So the plant waits
until its writers of `train/state` and `/clock` have matched the readers of the nodes named in
`departure_readers` (the controller, the recorder), and until the controller reports on
`control/status` that its `train/command` writer has matched its own readers; after
`match_timeout_s` the train goes anyway and `missing` says who will miss the start.
"""
from __future__ import annotations

import time

from rclpy.node import Node

from metro_ato.nodes.contract import load_contract
from metro_ato.nodes.qos import node_names, unmatched_readers


class DepartureGate:
    """`ready()` is True once the readers are matched or the wait timed out."""

    def __init__(self, node: Node, writers: dict, departure_readers: str,
                 match_timeout_s: float) -> None:
        """`writers`: {topic: the node's publisher of it} for train/state and /clock."""
        wanted = set(node_names(departure_readers))
        contract = load_contract()
        self._node = node
        self._readers = [(pub, sorted(wanted & set(contract[topic].subscribers)))
                         for topic, pub in writers.items()]
        self.wait_for_controller = "tracking_controller" in wanted
        self.controller_matched = False
        self._timeout_s = match_timeout_s
        self._since: float | None = None
        self.late: str | None = None   # who missed the start, once the gate opened without them

    def missing(self) -> list[str]:
        """'topic: node' of each required reader not matched yet, and the controller's
        writer until it reports its own readers matched."""
        missing = []
        for pub, nodes in self._readers:
            missing += unmatched_readers(self._node, pub, nodes)
        if self.wait_for_controller and not self.controller_matched:
            missing.append("/train/command: the controller has not reported its readers "
                           "matched (control/status)")
        return missing

    def ready(self) -> bool:
        """True when the train may depart: everyone is matched, or the wait is over (then
        `late` names who misses the start)."""
        missing = self.missing()
        now = time.perf_counter()
        if self._since is None:
            self._since = now
        waited = now - self._since
        if missing and waited < self._timeout_s:
            return False
        self._since = None
        self.late = (f"departed after {waited:.1f} s without " + "; ".join(missing)
                     + ": they miss the start of the trip") if missing else None
        return True
