"""What every node does with what it receives before the core sees it: decode it, count and
log a malformed message, count a message of another run and report each foreign source once
(on the node's events topic, with the publishers the graph shows on that topic). Neither kind
reaches the core."""
from __future__ import annotations

from typing import Any, Callable

from rclpy.node import Node

from metro_ato.errors import MessageError
from metro_ato.nodes.identity import ForeignMessage, describe


class InputGuard:
    """Decoding with the node's bookkeeping; `report(kind, message)` publishes an event."""

    def __init__(self, node: Node, report: Callable[[str, str], None] | None = None) -> None:
        self._node = node
        self._report = report
        self.rejected = 0                             # malformed messages
        self.foreign: dict[tuple[str, str], int] = {}  # (topic, run id or '') -> messages

    def decode(self, decode: Callable[..., Any], *args: Any) -> Any:
        """`decode(*args)`, or None when it raised MessageError (ForeignMessage included)."""
        try:
            return decode(*args)
        except ForeignMessage as exc:
            self.note_foreign(exc)
        except MessageError as exc:
            self.rejected += 1
            self._node.get_logger().error(f"ignored: {exc}")
        return None

    def note_foreign(self, exc: ForeignMessage) -> None:
        key = (self._node.resolve_topic_name(exc.topic), exc.run_id or "")
        first = key not in self.foreign
        self.foreign[key] = self.foreign.get(key, 0) + 1
        if not first:
            return
        publishers = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in
                             self._node.get_publishers_info_by_topic(key[0])})
        message = (f"ignoring messages of {describe(exc.run_id)} on {key[0]}: another run or "
                   f"participant shares this domain and namespace (publishers on the topic: "
                   f"{', '.join(publishers) or 'none seen'})")
        self._node.get_logger().warning(message)
        if self._report is not None:
            self._report("foreign-messages", message)

    def foreign_counts(self) -> list[dict[str, Any]]:
        """[{topic, run_id, messages}] of every foreign source seen."""
        return [{"topic": t, "run_id": r or None, "messages": n}
                for (t, r), n in sorted(self.foreign.items())]
