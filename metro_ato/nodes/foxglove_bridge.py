"""Hands a run's messages to its Foxglove view (`metro_ato.view.FoxgloveView`).

In one process the view taps the recorder (`tap_recorder`): every message the recorder takes in,
already filtered to the run's own (`recorder.own_message`) and stamped with its log time (sim
time), goes on to the view in the same callback, and no reader is added to the graph (a reader
more costs each 100 Hz publish a delivery; docs/NODES.md "Live view" has the figures). With
`--processes` the nodes run elsewhere and `FoxgloveBridge`, a node in the launcher's process,
reads every recorded contract topic itself with the contract's QoS, as the recorder does (latched
topics transient local, so it gets them when it joins late; streams reliable: the energy sums
every state, and a best-effort reader lost thousands of a trip's states to another process;
the writers keep the last samples, so a slow bridge never holds them up), each message of
another run left out with the recorder's own predicate, log time from `/clock` as the recorder
takes it.
"""
from __future__ import annotations

from rclpy.node import Node

from metro_ato.nodes.contract import load_contract
from metro_ato.nodes.messages import clock_ns_from_cdr
from metro_ato.nodes.qos import LATCHED_READER_DEPTH, message_class, qos_profile
from metro_ato.nodes.recorder import own_message

NAME = "foxglove_bridge"
STREAM_DEPTH = 1000


def tap_recorder(recorder, view) -> None:
    """Forward everything `recorder` records to `view` (same thread, same callback)."""
    recorder.taps.append(view.forward)


class FoxgloveBridge(Node):
    """Every contract topic of run `run_id` into `view`; see the module docstring."""

    def __init__(self, view, run_id: str = "", **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        self.view = view
        self.received = 0
        self._clock_ns = [0]
        self._subs = []
        for spec in load_contract().values():
            if "recorder" not in spec.subscribers:   # the topics a recording has
                continue
            name = self.resolve_topic_name(spec.name)
            if spec.qos.durability == "transient_local":
                qos = qos_profile(spec.qos, max(spec.qos.depth, LATCHED_READER_DEPTH))
            else:
                qos = qos_profile(spec.qos, STREAM_DEPTH)
            self._subs.append(self.create_subscription(
                message_class(spec.type_name), name,
                self._callback(name, own_message(spec.type_name, name, run_id)), qos,
                raw=True))

    def _callback(self, name: str, own):
        forward, clock_ns = self.view.forward, self._clock_ns

        if name == "/clock":
            def on_clock(data: bytes) -> None:
                clock_ns[0] = clock_ns_from_cdr(data)
                self.received += 1
                forward(name, data, clock_ns[0])
            return on_clock

        def on_message(data: bytes) -> None:
            if own is not None and not own(data):
                return
            self.received += 1
            forward(name, data, clock_ns[0])
        return on_message
