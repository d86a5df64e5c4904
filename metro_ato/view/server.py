"""A Foxglove WebSocket server for one run: its ROS 2 messages as they are, and the decoded view.

`FoxgloveView.forward(topic, cdr, log_time_ns)` takes every message of the run (the live graph's
recorder hands them over, a replay reads them from the file) and logs it twice:
- unchanged, on a channel of the topic's name with message encoding `cdr` and the `ros2msg`
  schema the recorder writes (`recording.schema.type_definition`), so Foxglove decodes it as it
  decodes the recording;
- decoded (`ViewBuilder`), as JSON on the view topics (`view/train`, `view/line`, `view/plan`,
  `view/events`; metro_ato/view/topics.py).
Log time is the message's log time (simulated time in the graph), and the server advertises the
`time` capability and broadcasts that time as it advances: Lichtblick's player (forked from
Foxglove's) stamps live messages with the time the server broadcasts, so plots use the
simulated time axis at any `--rate`.

The server never holds the run up. The plant steps (the state, the command that answers it,
`/clock`, the step's view) are served whole, at most `max_step_hz` of them per wall second (the
recording keeps them all); latched topics, statuses, events and the last state of a trip
always.
Nothing is encoded or sent on a channel nobody subscribed to. `log` hands a message to the
SDK's own threads and returns, a client that reads too slowly loses the oldest messages of its
queue (the SDK's `message_backlog_size`), and a failure inside the view is reported once and
switches the view off instead of reaching the caller. The SDK drops what is logged before a
client subscribes: the latched topics (line, plan, statuses, the events log) keep their last
messages and send them again when a client subscribes (every client subscribed to that topic
gets them once more).
"""
from __future__ import annotations

import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Iterable

import foxglove
import orjson
from foxglove import Channel, Schema
from foxglove.websocket import Capability

from metro_ato.errors import MetroAtoError
from metro_ato.recording.schema import SCHEMA_ENCODING, type_definition
from metro_ato.view.builder import ViewBuilder
from metro_ato.view.topics import contract_suffix, view_topics

DEFAULT_PORT = 8765
BACKLOG_MESSAGES = 4096   # per client: the oldest are dropped beyond this
STOP_TIMEOUT_S = 2.0      # at the end, clients get this long to take what is queued
FLUSH_S = 0.2             # and the last states this long before the server stops
DEFAULT_MAX_STEP_HZ = 200.0   # every 10 ms step up to twice real time (launch/live_view.py)
_STEP, _OF_STEP, _OTHER = "step", "of step", "other"


@dataclass(frozen=True)
class ServedTopic:
    """A ROS 2 topic the server forwards: its name, type and how many of its last messages a
    client that subscribes late gets (0: a stream, none)."""

    name: str
    type_name: str
    history: int = 0


class _History:
    """The last messages of a latched topic, for clients that subscribe later."""

    def __init__(self, depth: int) -> None:
        self.items: deque[tuple[bytes, int]] = deque(maxlen=depth)
        self.depth = depth
        self.version = 0

    def add(self, data: bytes, log_time_ns: int) -> None:
        self.items.append((data, log_time_ns))
        self.version += 1


class _Listener:
    """The SDK calls this from its own thread (with the GIL) as clients come and go."""

    def __init__(self, view: "FoxgloveView") -> None:
        self.view = view

    def on_subscribe(self, client, channel) -> None:
        self.view._on_subscribe(channel.id)

    def on_unsubscribe(self, client, channel) -> None:
        self.view._on_unsubscribe(channel.id)


class FoxgloveView:
    """The server, its channels and the view builder of one run; see the module docstring."""

    def __init__(self, topics: Iterable[ServedTopic], namespace: str = "",
                 host: str = "127.0.0.1", port: int = DEFAULT_PORT,
                 max_step_hz: float = DEFAULT_MAX_STEP_HZ, name: str = "metro_ato") -> None:
        """`max_step_hz`: plant steps served per wall second at most (0: every step)."""
        if not max_step_hz >= 0:
            raise MetroAtoError(f"max_step_hz = {max_step_hz!r} is not allowed: expected a "
                                "rate >= 0 per second (0: every step)")
        self._step_period_s = 1.0 / max_step_hz if max_step_hz else 0.0
        self._next_step_s = 0.0
        self._send_step = False
        self.subscriptions = 0            # active client subscriptions
        self.subscribed_once = False      # a client has subscribed to something
        self.forwarded = 0
        self.view_messages = 0
        self.failure: str | None = None
        self._time_ns = -1
        self._closed = False
        self._context = foxglove.Context()
        self._channels: dict[str, tuple[Channel, _History | None]] = {}
        self._histories: dict[int, tuple[Channel, _History]] = {}
        for topic in topics:
            definition = type_definition(topic.type_name)
            schema = Schema(name=definition.type_name, encoding=SCHEMA_ENCODING,
                            data=definition.schema_data)
            self._add(topic.name, Channel(topic.name, schema=schema, message_encoding="cdr",
                                          context=self._context), topic.history)
        self.view_topics = view_topics(namespace)
        self._view: dict[str, tuple[Channel, _History | None]] = {}
        for view_topic in self.view_topics.values():
            channel = Channel(view_topic.name, schema=view_topic.schema, context=self._context)
            self._view[view_topic.name] = self._add(view_topic.name, channel, view_topic.history)
        self._train_id = self._view[self.view_topics["train"].name][0].id()
        self.builder = ViewBuilder(namespace)
        self.builder.watch_train = False
        self._watched: dict[int, int] = {}   # channel id -> clients subscribed to it
        self._routes: dict[str, tuple] = {}
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, capabilities=[Capability.Time],
                server_listener=_Listener(self), context=self._context,
                message_backlog_size=BACKLOG_MESSAGES)
        except Exception as exc:   # the SDK raises RuntimeError with the OS's reason
            raise MetroAtoError(f"--foxglove: cannot serve on {host}:{port}: {exc} (choose "
                                "another --foxglove-port, or 0 for any free port)") from None
        self.host = host
        self.url = f"ws://{'localhost' if host in ('127.0.0.1', 'localhost') else host}:" \
                   f"{self._server.port}"

    def _add(self, name: str, channel: Channel, depth: int) -> tuple[Channel, _History | None]:
        history = _History(depth) if depth > 0 else None
        self._channels[name] = (channel, history)
        if history is not None:
            self._histories[channel.id()] = (channel, history)
        return channel, history

    @property
    def port(self) -> int:
        return self._server.port

    @property
    def topics(self) -> list[str]:
        """Every topic the server advertises."""
        return list(self._channels)

    # -- the run's messages --------------------------------------------------------------------
    def forward(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Serve one message of the run (raw CDR as received or recorded) and its view."""
        if self.failure is not None:
            return
        try:
            route = self._routes.get(topic)
            if route is None:
                route = self._route(topic)
            kind, channel_id, log, history, read = route
            watched = self._watched
            if kind is _STEP:   # a new plant step: serve it or skip it, with its command
                send = self._send_step = bool(watched) and self._step_due()
                self.builder.watch_train = send and self._train_id in watched
            elif kind is _OF_STEP:
                send = self._send_step
            else:
                send = True
                if history is not None:
                    history.add(data, log_time_ns)
            if send and channel_id in watched:
                if log_time_ns > self._time_ns:
                    self._time_ns = log_time_ns
                    self._server.broadcast_time(log_time_ns)
                log(data, log_time_ns, None)
            self.forwarded += 1
            if read is not None:
                outputs = read(data, log_time_ns)
                if outputs:
                    self._log_view(outputs)
        except Exception as exc:  # noqa: BLE001 - the run goes on without its view
            self._fail(exc)

    def _step_due(self) -> bool:
        """True when the next plant step may be served (`max_step_hz` per wall second)."""
        if self._step_period_s == 0.0:
            return True
        now = time.monotonic()
        if now < self._next_step_s:
            return False
        self._next_step_s = max(self._next_step_s + self._step_period_s, now)
        return True

    def _route(self, topic: str):
        """(kind, channel id, its log function, its history, the builder's reader) of a
        topic; kind: the step's state, part of the step (command, clock), or any other."""
        channel, history = self._channels.get(topic, (None, None))
        suffix = contract_suffix(topic)
        kind = _STEP if suffix == "train/state" else _OF_STEP if suffix in (
            "train/command", "/clock") else _OTHER
        # `base.log(data, log_time, sink_id)` is what `Channel.log` calls for bytes, without
        # its per-call type checks
        route = (kind, channel.id() if channel else -1, channel.base.log if channel else None,
                 history, self.builder.reader(topic))
        self._routes[topic] = route
        return route

    def _log_view(self, outputs) -> None:
        watched = self._watched
        for name, payload, log_time_ns in outputs:
            channel, history = self._view[name]
            if history is None and channel.id() not in watched:
                continue   # a stream nobody watches now: skip the encoding
            data = orjson.dumps(payload)
            if history is not None:
                history.add(data, log_time_ns)
            if watched and log_time_ns > self._time_ns:
                self._time_ns = log_time_ns
                self._server.broadcast_time(log_time_ns)
            channel.base.log(data, log_time_ns, None)
            self.view_messages += 1

    def _fail(self, exc: Exception) -> None:
        self.failure = f"{type(exc).__name__}: {exc}"
        print(f"warning: the Foxglove view stopped ({self.failure}); the run goes on",
              file=sys.stderr, flush=True)

    def _on_subscribe(self, channel_id: int) -> None:
        self.subscriptions += 1
        self.subscribed_once = True
        self._watched[channel_id] = self._watched.get(channel_id, 0) + 1
        if channel_id == self._train_id:
            self.builder.watch_train = True
        entry = self._histories.get(channel_id)
        if entry is None:
            return
        channel, history = entry
        while True:   # again if the run replaced a latched message meanwhile
            version = history.version
            for data, log_time_ns in list(history.items):
                channel.log(data, log_time=log_time_ns)
            if history.depth > 1 or history.version == version:
                return   # (a history's new entries reach the new client directly)

    def _on_unsubscribe(self, channel_id: int) -> None:
        self.subscriptions -= 1
        count = self._watched.get(channel_id, 0) - 1
        if count > 0:
            self._watched[channel_id] = count
        else:
            self._watched.pop(channel_id, None)
            if channel_id == self._train_id:
                self.builder.watch_train = False

    # -- waiting and closing -------------------------------------------------------------------
    def wait_for_client(self, timeout_s: float | None, stop: Callable[[], bool]) -> bool:
        """Block until a client has subscribed (True), `stop()` or the timeout (False)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.subscribed_once:
            if stop() or deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(0.05)
        return True

    def close(self) -> None:
        """Send the last states, then stop the server (clients see the connection close);
        again: nothing."""
        if self._closed:
            return
        self._closed = True
        if self.failure is None:
            try:
                last = self.builder.finish()
                self._log_view(last)
                if last and self._watched:
                    time.sleep(FLUSH_S)   # the SDK's stop may drop what its queues still hold
            except Exception as exc:  # noqa: BLE001
                self._fail(exc)
        # The SDK's stop waits until every client has its queue and the close handshake; one
        # that stopped reading would hold the run's end up until its TCP connection dies.
        stopping = threading.Thread(target=self._server.stop, name="foxglove-stop", daemon=True)
        stopping.start()
        stopping.join(STOP_TIMEOUT_S)
        if stopping.is_alive():
            print(f"warning: a Foxglove client did not take its last messages within "
                  f"{STOP_TIMEOUT_S:g} s: the server stops without it", file=sys.stderr,
                  flush=True)
