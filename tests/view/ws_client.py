"""A small Foxglove WebSocket client for the tests (protocol `foxglove.sdk.v1`, `websockets`).

Text frames are JSON (`serverInfo`, `advertise`, ...); binary frames start with an opcode:
1 message data (uint32 subscription id, uint64 log time in ns, payload), 2 time (uint64 ns).
"""
from __future__ import annotations

import json
import struct
import threading
import time
from dataclasses import dataclass, field

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"


@dataclass
class Received:
    """What one client got: messages by topic as (log time, payload), server times."""
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    times: list[int] = field(default_factory=list)
    closed: bool = False


class FoxgloveTestClient:
    """Connects, reads serverInfo and the advertised channels, subscribes, collects."""

    def __init__(self, url: str, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.ws = connect(url, subprotocols=[SUBPROTOCOL], max_size=None,
                                  open_timeout=5, close_timeout=1, legacy=True)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.subprotocol = self.ws.subprotocol
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}   # topic -> advertised channel
        self._topic_of_sub: dict[int, str] = {}
        self.received = Received()
        while not self.server_info or not self.channels:
            frame = self.ws.recv(timeout=timeout_s)
            if isinstance(frame, str):
                self._text(json.loads(frame))

    def _text(self, message: dict) -> None:
        if message["op"] == "serverInfo":
            self.server_info = message
        elif message["op"] == "advertise":
            for channel in message["channels"]:
                self.channels[channel["topic"]] = channel

    def subscribe(self, topics) -> None:
        subs = []
        for topic in topics:
            sub_id = len(self._topic_of_sub) + 1
            self._topic_of_sub[sub_id] = topic
            subs.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def collect(self, stop_after: int | None = None, timeout_s: float = 120.0,
                read_delay_s: float = 0.0) -> Received:
        """Read until the server closes (or `stop_after` messages, or the timeout)."""
        count, deadline = 0, time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline:
                try:
                    frame = self.ws.recv(timeout=1.0)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    self._text(json.loads(frame))
                    continue
                if frame[0] == 1:
                    sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                    topic = self._topic_of_sub[sub_id]
                    self.received.messages.setdefault(topic, []).append((log_time, frame[13:]))
                    count += 1
                    if stop_after is not None and count >= stop_after:
                        break
                    if read_delay_s:
                        time.sleep(read_delay_s)
                elif frame[0] == 2:
                    self.received.times.append(struct.unpack_from("<Q", frame, 1)[0])
        except ConnectionClosed:
            self.received.closed = True
        return self.received

    def close(self) -> None:
        self.ws.close()


def in_thread(fn, *args, **kwargs) -> tuple[threading.Thread, dict]:
    """Run fn in a daemon thread; the dict gets 'result' or 'error'."""
    out: dict = {}

    def target():
        try:
            out["result"] = fn(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            out["error"] = exc
    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    return thread, out
