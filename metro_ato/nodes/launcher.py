"""The launcher's node: sends `train/depart`, keeps the last `plan/status` and `train/status`,
and reports at once when another run's messages reach this one (`collisions`).

`GraphRun` (graph.py) keeps one beside the nodes of a process; launch/run.py's process graph
keeps one in the launching process to wait for the matches and send the departure.
"""
from __future__ import annotations

from typing import Any, Callable

from rclpy.node import Node
from rclpy.task import Future

from metro_ato.nodes.contract import load_contract
from metro_ato.nodes.guard import InputGuard
from metro_ato.nodes.messages import json_from_msg, json_msg
from metro_ato.nodes.qos import publisher, subscription
from metro_ato.nodes.runtime import SliceWaker


class Launcher(Node):
    """Sends the departure, keeps the last plan and train status, and collects every report
    of another run's messages (`collisions`), calling `on_collision(message)` at once."""

    def __init__(self, run_id: str = "", on_collision: Callable[[str], None] | None = None,
                 **kwargs) -> None:
        super().__init__("launcher", **kwargs)
        self.run_id = run_id
        self.plan_status: dict[str, Any] = {}
        self.train_status: dict[str, Any] = {}
        self.collisions: list[str] = []
        self._on_collision = on_collision
        self.finished = Future()  # done when the trip ends or planning fails
        self.reads_clock = True   # False when an in-process recorder drives the shared clocks
        self.waker = SliceWaker(self)
        self.guard = InputGuard(self, lambda _kind, message: self.collision(message))
        self._trips = 0
        self._depart_pub = publisher(self, "train/depart")
        self._subs = [subscription(self, "plan/status", self._on_plan),
                      subscription(self, "train/status", self._on_train),
                      subscription(self, "train/events",
                                   lambda msg: self._on_event("train/events", msg)),
                      subscription(self, "control/events",
                                   lambda msg: self._on_event("control/events", msg))]

    def collision(self, message: str) -> None:
        if message not in self.collisions:
            self.collisions.append(message)
            if self._on_collision is not None:
                self._on_collision(message)

    def _on_plan(self, msg) -> None:
        status = self.guard.decode(json_from_msg, "plan/status", msg, self.run_id)
        if status is None:
            return
        self.plan_status = status
        if status.get("state") == "failed" and not self.finished.done():
            self.finished.set_result("plan-failed")
            self.waker.wake()

    def _on_train(self, msg) -> None:
        status = self.guard.decode(json_from_msg, "train/status", msg, self.run_id)
        if status is None:
            return
        self.train_status = status
        if status.get("state") in ("arrived", "overrun") and not self.finished.done():
            self.finished.set_result(status["state"])
            self.waker.wake()

    def _on_event(self, topic_name: str, msg) -> None:
        event = self.guard.decode(json_from_msg, topic_name, msg, self.run_id)
        if event is not None and event.get("event") == "foreign-messages":
            self.collision(str(event.get("message")))

    def depart(self) -> None:
        self._trips += 1
        self._depart_pub.publish(json_msg({"trip": self._trips}, self.run_id))

    def foreign_publishers(self, expected_nodes: set[str]) -> list[str]:
        """What the graph shows of another run or participant on this domain and namespace
        (its messages are ignored by the run id): one line naming the topics with more
        publishers than this graph has, or nothing."""
        crowded = []
        for spec in load_contract().values():
            if spec.publisher in expected_nodes:
                name = self.resolve_topic_name(spec.name)
                count = self.count_publishers(name)
                if count > 1:
                    crowded.append(f"{name} ({count})")
        if not crowded:
            return []
        return [f"another run or participant shares this domain and namespace: "
                f"{len(crowded)} topics have more publishers than this graph has: "
                + ", ".join(crowded)]

    def unmatched(self, expected_nodes: set[str]) -> list[str]:
        """Contract links not yet matched, as 'topic: what is missing' (empty: all matched)."""
        missing = []
        for spec in load_contract().values():
            name = self.resolve_topic_name(spec.name)
            wanted_pub = spec.publisher in expected_nodes
            subs = [s for s in spec.subscribers if s in expected_nodes
                    or s == "launcher" and (self.reads_clock or spec.name != "/clock")]
            if wanted_pub and self.count_publishers(name) < 1:
                missing.append(f"{name}: no publisher")
            if self.count_subscribers(name) < len(subs):
                missing.append(f"{name}: {self.count_subscribers(name)} of {len(subs)} "
                               "subscribers")
        return missing
