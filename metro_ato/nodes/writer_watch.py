"""The recorder's report of the writers its readers have matched (`recorder/status`).

A reliable writer sends to a reader as soon as the writer has matched it; the reader drops
what comes before it has matched the writer in turn (volatile durability keeps no history
for it). The plant's departure gate sees only its own writers' side, so the recorder says
which of the graph's volatile streams it hears: a topic is listed once its contract publisher
in the recorder's namespace is discovered and every discovered writer of it is matched.
"""
from __future__ import annotations

from rclpy.node import Node

from metro_ato.nodes.messages import json_msg
from metro_ato.nodes.pacing import Poller
from metro_ato.nodes.parameters import NODES
from metro_ato.nodes.qos import publisher, unmatched_peers


def watched_streams(contract: dict) -> dict[str, str]:
    """{topic: publishing node} of the volatile topics a graph node (of `NODES`, the
    recorder aside) publishes."""
    return {name: spec.publisher for name, spec in contract.items()
            if spec.qos.durability == "volatile" and spec.publisher in NODES
            and spec.publisher != "recorder"}


class WriterWatch:
    """Publishes `recorder/status` whenever the set of matched streams grows; stops looking
    once every watched stream is matched."""

    def __init__(self, node: Node, contract: dict, subscriptions: dict, run_id: str) -> None:
        """`subscriptions`: {contract topic: the recorder's subscription of it}."""
        self._node, self._run_id = node, run_id
        self._watched = {topic: (subscriptions[topic], writer)
                         for topic, writer in watched_streams(contract).items()
                         if topic in subscriptions}
        self.matched: set[str] = set()
        self._pub = publisher(node, "recorder/status")
        self._publish()
        self._poller = Poller(node, self._look)

    def _look(self) -> bool:
        matched = {topic for topic, (sub, writer) in self._watched.items()
                   if topic in self.matched or not unmatched_peers(self._node, sub, [writer])}
        if matched != self.matched:
            self.matched = matched
            self._publish()
        return len(matched) == len(self._watched)

    def _publish(self) -> None:
        self._pub.publish(json_msg({"state": "recording",
                                    "writers_matched": sorted(self.matched)}, self._run_id))
