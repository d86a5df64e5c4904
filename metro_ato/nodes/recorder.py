"""Recorder node: every contract topic it subscribes to (all but its own status) as raw CDR
into a rosbag2-compatible MCAP file.

Subscribes first (raw, with the contract's QoS, deep queues so nothing is dropped), then the
launcher waits until every publisher is matched before the train departs. Log time is the
receive time on the node's clock (sim time under `use_sim_time`). Publish time is the DDS source
timestamp on the wall clock (as rosbag2 records it), except under `use_sim_time`: there it is the
receive time on the sim clock, which in lockstep is the send time too (no sim time passes in
transit), keeps the recording deterministic, and spares the per-message info conversion. `clock_listeners` are called with every /clock time received (a graph in one process
drives its nodes' clocks from here instead of a second /clock reader). `taps` are called with
every message recorded, as (topic, raw CDR, log time) (the live Foxglove view takes the run's
messages from here instead of readers of its own). `close()` finishes the file; it runs on
shutdown, Ctrl-C and SIGTERM.

It reports on `recorder/status` which of the graph's streams its readers have matched
(`WriterWatch`): the plant departs only once they have, since a volatile reader drops what a
writer sent before the reader matched it.

With a `run_id`, only the run's own messages are recorded (`own_message`): another run's, or a
stray publisher's, are counted in `foreign` and left out, so a recording never mixes runs.
Topics whose type carries no run id (/clock, plan/request) are recorded as they come.
"""
from __future__ import annotations

import struct
import sys
from dataclasses import replace
from typing import Callable

from rclpy.node import Node
from rclpy.subscription import Subscription

from metro_ato.errors import MetroAtoError
from metro_ato.nodes.contract import load_contract
from metro_ato.nodes.declare import declare_parameters
from metro_ato.nodes.identity import check_run_id, rows_label, with_document_header
from metro_ato.nodes.qos import LATCHED_READER_DEPTH, message_class, qos_profile
from metro_ato.nodes.runtime import run_node
from metro_ato.nodes.writer_watch import WriterWatch
from metro_ato.recording import Rosbag2McapWriter

NAME = "recorder"
RECORD_DEPTH = 1000  # 10000 made every delivery 30 % slower here; 1000 costs nothing
_CLOCK = struct.Struct("<iI")


def own_message(type_name: str, topic_name: str, run_id: str):
    """A predicate on the raw CDR of `topic_name` messages: True for those of run `run_id`
    (None: every message, for types that carry no run id or a recorder of no run)."""
    if not run_id:
        return None
    if type_name == "std_msgs/msg/Float64MultiArray":
        label = rows_label(run_id).encode() + b"\x00"
        expected = struct.pack("<I", len(label)) + label   # dim[0].label after 8 bytes
        return lambda data: data[8:8 + len(expected)] == expected
    if type_name == "std_msgs/msg/String":
        if topic_name.endswith(("line/description", "line/vehicle")):
            header = with_document_header("", run_id).encode()
            return lambda data: data[8:8 + len(header)] == header
        end = f'"run_id": "{run_id}"}}'.encode()   # json_msg puts the run id last
        return lambda data: data.rstrip(b"\x00").endswith(end)
    return None


class Recorder(Node):
    """Records every contract topic of its run; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        settings = declare_parameters(self, NAME)
        self.run_id = check_run_id(settings["run_id"])
        if not settings["output"]:
            raise MetroAtoError("recorder: parameter 'output' = '' is not allowed: expected the "
                                "path of the MCAP file to write")
        self.writer = Rosbag2McapWriter(settings["output"],
                                        chunk_size_bytes=settings["chunk_size_bytes"])
        self.received: dict[str, int] = {}
        self.foreign: dict[str, int] = {}
        self._latest_clock_ns = [-1]
        self.clock_listeners: list[Callable[[int], None]] = []
        self.taps: list[Callable[[str, bytes, int], None]] = []
        self._raw_subs = []
        with_info = not self.get_parameter("use_sim_time").value
        contract = load_contract()
        streams = {spec.name: self._record(spec, with_info) for spec in contract.values()
                   if NAME in spec.subscribers}
        self._writers = WriterWatch(self, contract, streams, self.run_id)

    def _record(self, spec, with_info: bool):
        """The raw reader that records contract topic `spec` into its channel of the file."""
        name = self.resolve_topic_name(spec.name)
        self.writer.add_topic(name, spec.type_name, spec.qos)
        self.received[name] = self.foreign[name] = 0
        if spec.qos.durability == "transient_local":
            qos = qos_profile(spec.qos, max(spec.qos.depth, LATCHED_READER_DEPTH))
        else:  # never drop on this side: a writer's KEEP_LAST does not bind its readers
            qos = qos_profile(replace(spec.qos, history="keep_all",
                                      depth=max(RECORD_DEPTH, spec.qos.depth)))
        own = own_message(spec.type_name, name, self.run_id)
        sub = self.create_subscription(message_class(spec.type_name), name,
                                       self._callback(name, own), qos, raw=True)
        if with_info:
            # rclpy marks a callback that takes one argument "message only"; EventsExecutor
            # then passes (message, info) as one tuple when told otherwise, whereas its
            # two-argument calls crash here (ROS2_NOTES.md). The callback takes both forms.
            sub._callback_type = Subscription.CallbackType.WithMessageInfo
        self._raw_subs.append(sub)
        return sub

    @property
    def writers_matched(self) -> set[str]:
        """The watched streams whose writers this recorder's readers have matched."""
        return self._writers.matched

    @property
    def topics(self) -> list[str]:
        return list(self.received)

    def _callback(self, name: str, own):
        writer, clock, received, foreign = self.writer, self.get_clock(), self.received, self.foreign
        sim_time = self.get_parameter("use_sim_time").value
        latest, listeners = self._latest_clock_ns, self.clock_listeners
        taps = self.taps
        if name == "/clock" and sim_time:
            def on_clock(data: bytes) -> None:
                # The receive time on sim time is the clock just received: parse the CDR
                # (4-byte header, int32 sec, uint32 nanosec) instead of asking the time source.
                sec, nsec = _CLOCK.unpack_from(data, 4)
                now = latest[0] = sec * 1_000_000_000 + nsec
                writer.write(name, data, now, now)
                received[name] += 1
                for listener in listeners:
                    listener(now)
                for tap in taps:
                    tap(name, data, now)
            return on_clock
        if sim_time:
            def on_message_sim(data: bytes) -> None:
                if own is not None and not own(data):
                    foreign[name] += 1
                    return
                now = latest[0] if latest[0] >= 0 else clock.now().nanoseconds
                writer.write(name, data, now, now)
                received[name] += 1
                for tap in taps:
                    tap(name, data, now)
            return on_message_sim

        def on_message(data, info=None) -> None:
            if info is None:  # EventsExecutor: one (message, info) tuple
                data, info = data
            if own is not None and not own(data):
                foreign[name] += 1
                return
            now = clock.now().nanoseconds
            sent = info.get("source_timestamp")
            writer.write(name, data, now, sent if type(sent) is int and sent > 0 else now)
            received[name] += 1
            for tap in taps:
                tap(name, data, now)
        return on_message

    def close(self) -> None:
        self.writer.close()


def main(args: list[str] | None = None) -> int:
    """Entry point of the node in its own process."""
    return run_node(Recorder, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
